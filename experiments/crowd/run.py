"""One run of the crowd study: train the swarm, then evaluate the greedy policy.

:func:`run_crowd` is a pure function of its :class:`~experiments.crowd.spec.CrowdSpec` (no timings
inside; the runner records those), so any backend, process or order gives the same result.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments import cli
from experiments.crowd.spec import CrowdSpec, make_env, run_seeds
from experiments.episodes import Episode, run_episode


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
    """Train the swarm, evaluate it greedily; return tidy per-robot and per-team rows (and a replay)."""
    from swarmpqa.policy import make_policy

    seeds = run_seeds(spec)
    env = make_env(spec)
    env.reset(seed=seeds["map"])
    name, options = cli.policy_options(spec.policy, spec.strategy)
    policy = make_policy(name, env, seed=seeds["learner"], **options)
    robots, teams = [], []
    policy.train(True)
    for p, s in enumerate(seeds["train"]):
        ep = run_episode(env, policy, seed=s, options={"keep_map": True}, learn=True)
        robots += [{"phase": "train", "episode": p, **r} for r in ep.robots]
        teams.append({"phase": "train", "episode": p, **ep.team})
    policy.train(False)
    replay = None
    for e, s in enumerate(seeds["eval"]):
        ep = run_episode(env, policy, seed=s, options={"keep_map": True}, learn=False,
                         record=spec.record and e == 0)
        robots += [{"phase": "eval", "episode": e, **r} for r in ep.robots]
        teams.append({"phase": "eval", "episode": e, **ep.team})
        if ep.positions is not None:
            replay = _replay(ep, seeds)
    return {"tables": {"robots": robots, "teams": teams}, "replay": replay}
