"""One run of the crowd study: train the swarm, evaluate the greedy policy on held-out tasks as it learns.

:func:`run_crowd` is a pure function of its :class:`~experiments.crowd.spec.CrowdSpec`, so any
backend, process or order gives the same result -- all but the ``train_seconds`` column of its
``progress`` table (one row per evaluation point: the training periods, agent-steps and wall-clock
seconds of training before it), which is measured. Evaluation flies a deep copy of the policy, so it
cannot change training: the training rows of a run are the same whatever ``eval_every`` is. A policy
trained in agent-steps on the batched env runs through :mod:`experiments.crowd.trained`; a checkpoint
(``spec.checkpoint``) is loaded and evaluated once.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from experiments import cli, variants
from experiments.crowd.evaluation import evaluate, replay, task_id
from experiments.crowd.spec import CrowdSpec, make_env, phase_one_seed, run_seeds, subtask_env
from experiments.crowd.trained import run_trained
from experiments.episodes import run_episode


def run_crowd(spec: CrowdSpec, out_dir: str | Path | None = None) -> dict[str, Any]:
    """Train, evaluating at ``spec.eval_points()``; return tidy per-robot and per-team rows of every
    training period and evaluation episode, the ``progress`` at every evaluation point, the replay of the
    recorded episode, and how many evaluation tasks coincide with a training task (0 unless the
    scenario's starts and goals are fixed slots). A policy trained in agent-steps saves its final
    checkpoint under ``out_dir/checkpoints/`` when ``out_dir`` is given."""
    if spec.trains_on_steps:
        return run_trained(spec, out_dir)
    from swarmpqa.policy import make_policy

    seeds = run_seeds(spec)
    env = make_env(spec)
    env.reset(seed=seeds["map"])
    name, options = cli.policy_options(spec.policy, spec.strategy)
    if spec.checkpoint:
        options["path"] = spec.checkpoint
    if spec.policy == cli.LAYERED:
        options.update(variants.learner_options(spec.phase_two, spec.learner))
    policy = make_policy(name, env, seed=seeds["learner"], **options)
    probe = _probe(policy)
    points = spec.eval_points()
    robots, teams, progress, train_tasks, eval_tasks, replay_ = [], [], [], set(), [], None
    agent_steps, seconds, phase_one, diagnostics = 0, 0.0, [], []
    if spec.training == variants.TWO_PHASE:
        phase_one, agent_steps, seconds = variants.phase_one(
            policy, lambda task, seed: subtask_env(spec, task, seed), spec.phase_one_periods, phase_one_seed(spec))
    for p in range(spec.train_periods + 1):
        if p in points:
            last = p == spec.train_periods
            head = {"point": points.index(p), "period": p, "agent_steps": None if spec.checkpoint else agent_steps}
            eval_probe = None if probe is None else type(probe)()
            r, t, eps = evaluate(env, policy, seeds, head, record=spec.record and last, copy=spec.train_periods > 0,
                                 probe=eval_probe)
            robots += r
            teams += t
            progress.append({**head, "train_seconds": None if spec.checkpoint else seconds})
            if probe is not None:
                diagnostics += _diagnostics(head, probe, eval_probe, policy)
            eval_tasks = [task_id(ep.starts, ep.goals) for ep in eps]
            if last and eps[0].positions is not None:
                replay_ = replay(eps[0], seeds)
        if p == spec.train_periods:
            break
        policy.train(True)
        t0 = time.perf_counter()
        ep = run_episode(env, policy, seed=seeds["train"][p], options={"keep_map": True}, learn=True)
        seconds += time.perf_counter() - t0
        agent_steps += sum(r["steps"] for r in ep.robots)
        head = {"phase": "train", "period": p, "episode": p}
        robots += [{**head, **r} for r in ep.robots]
        teams.append({**head, **ep.team})
        train_tasks.add(task_id(ep.starts, ep.goals))
    seen = sum(t in train_tasks for t in eval_tasks)
    tables = {"robots": robots, "teams": teams, "progress": progress}
    if diagnostics:
        tables["diagnostics"] = diagnostics
    if phase_one:
        tables["phase_one"] = phase_one
    return {"tables": tables, "replay": replay_,
            "heldout": {"eval_tasks": len(eval_tasks), "seen_in_training": seen}}


def _probe(policy: Any) -> Any:
    """A diagnostics probe on the layered learner (None for any other policy)."""
    if not hasattr(policy, "probe"):
        return None
    from swarmpqa.learning.diagnostics import Probe

    policy.probe = Probe()
    return policy.probe


def _diagnostics(head: dict[str, Any], probe: Any, eval_probe: Any, policy: Any) -> list[dict[str, Any]]:
    """Two rows at an evaluation point: the training steps since the previous point (with the tables'
    coverage and Q change) and the greedy evaluation; the training counters start again."""
    rows = [{**head, "phase": "train", **probe.summary(), **probe.tables(policy)},
            {**head, "phase": "eval", **eval_probe.summary()}]
    probe.clear()
    return rows
