"""One run of the paper reproduction: one learner through the curriculum, its greedy policy evaluated on
held-out periods as it learns. Evaluation flies a deep copy of the policy, so it cannot change training."""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments import cli, variants
from experiments.episodes import Episode, frozen_copy, run_episode
from experiments.paper.spec import PaperSpec, make_env, map_rows, subtask_env, task_seeds

PERIOD_FIELDS = ("start_goal_distance", "success", "outcome", "partner", "steps", "path_length", "shortest_path",
                 "path_efficiency", "contacts_obstacle", "contacts_wall", "return")


def period_row(ep: Episode) -> dict[str, Any]:
    """The tidy row of a one-robot episode."""
    r = {**ep.robots[0], "start_goal_distance": float(np.hypot(*(ep.starts[0] - ep.goals[0])))}
    return {k: r[k] for k in PERIOD_FIELDS}


def run_paper(spec: PaperSpec) -> dict[str, Any]:
    """Train one learner (after phase one, for two-phase training) through the curriculum, evaluating it at
    ``spec.eval_points()``; return tidy rows of every training period, every evaluation period and every
    phase-one period, and the first final evaluation's path (Fig. 7). ``cum_steps`` and ``train_steps``
    count phase one's agent-steps too.

    A pure function of ``spec``, like every run function of :mod:`experiments.runner`.
    """
    from swarmpqa.policy import make_policy

    seeds = task_seeds(spec)
    env = make_env(spec)
    env.reset(seed=seeds["map"])
    env.reset(seed=seeds["goal"], options={"keep_map": True})
    goal = np.array(env.goals, float, copy=True)  # (1, 2)

    def options_at(distance: float) -> dict[str, Any]:
        # the env draws the start (seeded by the period's reset seed) about ``distance`` from the goal
        return {"keep_map": True, "goals": goal, "start_distance": distance}

    # the same map (built from the same seed; only the step limit differs), for the greedy periods
    eval_env = make_env(spec, max_steps=spec.eval_max_steps)
    eval_env.reset(seed=seeds["map"])
    if map_rows(eval_env) != map_rows(env):
        raise RuntimeError("the evaluation env did not rebuild the training map from its seed")
    name, options = cli.policy_options(spec.policy, spec.strategy)
    options.update(variants.learner_options(spec.phase_two, spec.learner))
    policy = make_policy(name, env, seed=seeds["learner"], **options)
    phase_one, total = [], 0
    if spec.training == variants.TWO_PHASE:
        phase_one, total, _ = variants.phase_one(policy, lambda task, seed: subtask_env(spec, task, seed),
                                                 spec.phase_one_periods, seeds["phase_one"])
    points = set(spec.eval_points())
    rows, evals, path = [], [], None
    for p in range(spec.periods + 1):
        if p in points:
            frozen = frozen_copy(policy, env, eval_env)
            for e, s in enumerate(seeds["eval"]):
                last = p == spec.periods and e == 0
                ev = run_episode(eval_env, frozen, seed=s, learn=False, record=last,
                                 options=options_at(spec.final_distance))
                evals.append({"period": p, "episode": e, "start_distance": spec.final_distance, **period_row(ev)})
                if last:
                    path = np.round(ev.trajectories()[0], 1).tolist()
        if p == spec.periods:
            break
        policy.train(True)
        d = spec.distance(p)
        ep = run_episode(env, policy, seed=seeds["periods"][p], learn=True, options=options_at(d))
        total += ep.robots[0]["steps"]
        rows.append({"period": p, "start_distance": d, **period_row(ep), "cum_steps": total})
    tables = {"periods": rows, "eval": evals, **({"phase_one": phase_one} if phase_one else {})}
    return {"tables": tables, "path": path, "goal": goal[0].tolist(), "map": map_rows(env),
            "train_steps": total}
