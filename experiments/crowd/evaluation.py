"""The crowd study's greedy evaluation, shared by every run: fly the held-out tasks on the run's map, and
what a result holds that is measured rather than computed (:data:`MEASURED`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments.episodes import Episode, frozen_copy, run_episode

MEASURED = ("train_seconds",)  # the columns of a result that are measured, not computed from the spec


def without_timings(result: dict[str, Any]) -> dict[str, Any]:
    """``result`` without its :data:`MEASURED` columns: the part that is a pure function of the spec."""
    tables = {name: [{k: v for k, v in row.items() if k not in MEASURED} for row in rows]
              for name, rows in result.get("tables", {}).items()}
    return {**result, "tables": tables}


def task_id(starts: np.ndarray, goals: np.ndarray) -> bytes:
    """A task's identity: its starts and goals (rounded to 1e-6 units)."""
    return np.round(np.concatenate([starts, goals]), 6).tobytes()


def evaluate(env: Any, policy: Any, seeds: dict, head: dict[str, Any], record: bool, copy: bool = True,
             probe: Any = None) -> tuple[list[dict], list[dict], list[Episode]]:
    """Fly the held-out tasks ``seeds["eval"]`` greedily on the run's map with a frozen copy of ``policy``
    (``copy=False``: the policy itself, switched to evaluation); rows start with ``head``; ``record`` keeps
    the first episode's positions and actions; ``probe`` (a layered learner's diagnostics probe) watches
    the evaluation flights, and the policy's own probe is put back afterwards."""
    own = getattr(policy, "probe", None)
    if copy:
        frozen = frozen_copy(policy, env)
    else:  # nothing to protect: a fixed policy, a loaded checkpoint or a snapshot
        frozen = policy
        frozen.train(False)
    if probe is not None:
        frozen.probe = probe
    robots, teams, episodes = [], [], []
    for e, s in enumerate(seeds["eval"]):
        ep = run_episode(env, frozen, seed=s, options={"keep_map": True}, learn=False, record=record and e == 0)
        if probe is not None:
            names = env.possible_agents
            probe.end_episode({names[r["robot"]]: r["outcome"] for r in ep.robots})
        row = {"phase": "eval", **head, "episode": e}
        robots += [{**row, **r} for r in ep.robots]
        teams.append({**row, **ep.team})
        episodes.append(ep)
    if probe is not None:
        frozen.probe = own if frozen is policy else None
    return robots, teams, episodes


def replay(ep: Episode, seeds: dict) -> dict[str, Any]:
    """The recorded episode ``ep`` (positions, actions) with the seeds that replay it through the env."""
    return {
        "map_seed": seeds["map"],
        "eval_seed": seeds["eval"][0],
        "goals": ep.goals.tolist(),
        "positions": np.round(ep.positions, 2).tolist(),
        "actions": ep.actions.tolist(),
        "done_at": ep.done_at.tolist(),
    }
