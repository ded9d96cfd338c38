"""One run of the crowd study: train the swarm, evaluate the greedy policy on held-out tasks as it learns.

:func:`run_crowd` is a pure function of its :class:`~experiments.crowd.spec.CrowdSpec` (no timings
inside; the runner records those), so any backend, process or order gives the same result. Evaluation
flies a deep copy of the policy, so it cannot change training: the training rows of a run are the same
whatever ``eval_every`` is.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments import cli
from experiments.crowd.spec import CrowdSpec, make_env, run_seeds
from experiments.episodes import Episode, frozen_copy, run_episode


def _task(ep: Episode) -> bytes:
    """A task's identity: its starts and goals (rounded to 1e-6 units)."""
    return np.round(np.concatenate([ep.starts, ep.goals]), 6).tobytes()


def _evaluate(env: Any, policy: Any, spec: CrowdSpec, seeds: dict, period: int, record: bool,
              ) -> tuple[list[dict], list[dict], list[Episode]]:
    if spec.train_periods > 0:
        frozen = frozen_copy(policy, env)
    else:  # a fixed policy: nothing to protect
        frozen = policy
        frozen.train(False)
    robots, teams, episodes = [], [], []
    for e, s in enumerate(seeds["eval"]):
        ep = run_episode(env, frozen, seed=s, options={"keep_map": True}, learn=False, record=record and e == 0)
        head = {"phase": "eval", "period": period, "episode": e}
        robots += [{**head, **r} for r in ep.robots]
        teams.append({**head, **ep.team})
        episodes.append(ep)
    return robots, teams, episodes


def _replay(ep: Episode, seeds: dict) -> dict[str, Any]:
    return {
        "map_seed": seeds["map"],
        "eval_seed": seeds["eval"][0],
        "goals": ep.goals.tolist(),
        "positions": np.round(ep.positions, 2).tolist(),
        "actions": ep.actions.tolist(),
        "done_at": ep.done_at.tolist(),
    }


def run_crowd(spec: CrowdSpec) -> dict[str, Any]:
    """Train, evaluating at ``spec.eval_points()``; return tidy per-robot and per-team rows of every
    training period and evaluation episode, the replay of the recorded episode, and how many evaluation
    tasks coincide with a training task (0 unless the scenario's starts and goals are fixed slots)."""
    from swarmpqa.policy import make_policy

    seeds = run_seeds(spec)
    env = make_env(spec)
    env.reset(seed=seeds["map"])
    name, options = cli.policy_options(spec.policy, spec.strategy)
    policy = make_policy(name, env, seed=seeds["learner"], **options)
    points = set(spec.eval_points())
    robots, teams, train_tasks, eval_tasks, replay = [], [], set(), [], None
    for p in range(spec.train_periods + 1):
        if p in points:
            last = p == spec.train_periods
            r, t, eps = _evaluate(env, policy, spec, seeds, p, record=spec.record and last)
            robots += r
            teams += t
            eval_tasks = [_task(ep) for ep in eps]
            if last and eps[0].positions is not None:
                replay = _replay(eps[0], seeds)
        if p == spec.train_periods:
            break
        policy.train(True)
        ep = run_episode(env, policy, seed=seeds["train"][p], options={"keep_map": True}, learn=True)
        head = {"phase": "train", "period": p, "episode": p}
        robots += [{**head, **r} for r in ep.robots]
        teams.append({**head, **ep.team})
        train_tasks.add(_task(ep))
    seen = sum(t in train_tasks for t in eval_tasks)
    return {"tables": {"robots": robots, "teams": teams}, "replay": replay,
            "heldout": {"eval_tasks": len(eval_tasks), "seen_in_training": seen}}
