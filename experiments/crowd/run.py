"""One run of the crowd study: train the swarm, evaluate the greedy policy on held-out tasks as it learns.

A run is its *plan* (:func:`crowd_plan`): the episodes it flies, in order -- an evaluation of a frozen copy
at every evaluation point, a training period between them -- and the rows it makes of them. Two drivers
fly a plan (:mod:`experiments.flights`): :func:`run_crowd` flies one run through the PettingZoo dicts, and
:func:`run_crowd_batch` flies many runs of one setting and one learner at once on a batched env, with the
same results (all but the measured ``train_seconds``).

:func:`run_crowd` is a pure function of its :class:`~experiments.crowd.spec.CrowdSpec`, so any
backend, process or order gives the same result -- all but the ``train_seconds`` column of its
``progress`` table (one row per evaluation point: the training periods, agent-steps and wall-clock
seconds of training before it), which is measured. Evaluation flies a deep copy of the policy, so it
cannot change training: the training rows of a run are the same whatever ``eval_every`` is. A policy
trained in agent-steps on the batched env runs through :mod:`experiments.crowd.trained`; a checkpoint
(``spec.checkpoint``) is loaded and evaluated once.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from experiments import cli, variants
from experiments.crowd.evaluation import replay, task_id
from experiments.crowd.spec import (
    CrowdSpec,
    env_options,
    make_env,
    phase_one_seed,
    run_seeds,
    subtask_env,
    training_tasks,
)
from experiments.crowd.trained import run_trained
from experiments.episodes import frozen_copy
from experiments.flights import JOIN, Flight, Fork, Plan, fly, fly_alone
from experiments.runner import Batching


def run_crowd(spec: CrowdSpec, out_dir: str | Path | None = None) -> dict[str, Any]:
    """Train, evaluating at ``spec.eval_points()``; return tidy per-robot and per-team rows of every
    training period and evaluation episode, the ``progress`` at every evaluation point, the replay of the
    recorded episode, and how many evaluation tasks coincide with a training task (0 unless the
    scenario's starts and goals are fixed slots). A policy trained in agent-steps saves its final
    checkpoint under ``out_dir/checkpoints/`` when ``out_dir`` is given."""
    if spec.trains_on_steps:
        return run_trained(spec, out_dir)
    env = make_env(spec)
    return fly_alone(crowd_plan(spec, env), env, run_seeds(spec)["map"])


def batchable(spec: CrowdSpec) -> bool:
    """Whether :func:`run_crowd_batch` flies ``spec`` (the layered learner trained in periods)."""
    return spec.policy == cli.LAYERED and not spec.checkpoint and not spec.trains_on_steps


def batch_key(spec: CrowdSpec) -> tuple | None:
    """Runs with the same key can fly in one batch -- settings with the same robots and step limit: the
    scenario and density only draw each world's map (:data:`swarmpqa.world_configs.MAP_FIELDS`), and the
    learners' configurations may differ -- and ``None`` for a run that flies alone (not :func:`batchable`)."""
    if not batchable(spec):
        return None
    return (spec.n_agents, spec.max_steps)


def run_crowd_batch(specs: Sequence[CrowdSpec], lanes: int | None = None) -> list[dict[str, Any]]:
    """:func:`run_crowd` of every spec (all :func:`batchable`, one :func:`batch_key`), flown together: run
    ``k`` in world ``k`` of one batched env whose world ``k`` draws its maps as the run's setting does, and
    its evaluations beside its training in worlds ``k + R``, ... (``lanes`` worlds a run, default
    :data:`LANES`; the results do not depend on it, the steps the batch takes do)."""
    specs = list(specs)
    lanes = LANES if lanes is None else lanes
    if not specs:
        return []
    if len({batch_key(s) for s in specs}) != 1 or batch_key(specs[0]) is None:
        raise ValueError("run_crowd_batch flies layered learners of one robot count and step limit only")
    if not isinstance(lanes, int) or lanes < 1:
        raise ValueError(f"run_crowd_batch: lanes must be a positive integer, got {lanes!r}")
    from swarmpqa.vector import vector_env

    # every run's own options: they differ in what draws a world's map only (batch_key)
    venv = vector_env(lanes * len(specs), autoreset=False, metrics=True,
                      world_options=[env_options(s) for s in specs] * lanes, **env_options(specs[0]))
    runs = []
    for s in specs:
        runs.append((run_seeds(s)["map"], crowd_plan(s, make_env(s))))
    return fly(runs, venv)


BATCHING = Batching(batch_key, run_crowd_batch, size=64)  # how the study's runs fly together
LANES = 2  # worlds a run flies in on the batched env: its training, and an evaluation beside it (3: 7 % fewer
# steps on the 40-run study of BENCHMARKS.md, 10 % on a 64-run unit of today's default, for half again the worlds)


def crowd_plan(spec: CrowdSpec, env: Any) -> Plan:
    """The run's episodes and the rows made of them (see the module docstring); ``env`` is an env of the
    run's setting that the policy is built for (the driver flies the episodes elsewhere)."""
    from swarmpqa.policy import make_policy

    seeds = run_seeds(spec)
    name, options = cli.policy_options(spec.policy, spec.strategy)
    if spec.checkpoint:
        options["path"] = spec.checkpoint
    if spec.policy == cli.LAYERED:
        options.update(variants.learner_options(spec.phase_two, spec.learner))
    if spec.mask:
        options["mask"] = spec.mask
    policy = make_policy(name, env, seed=seeds["learner"], **options)
    run = _Run(spec, env, seeds, policy, _probe(policy))
    if spec.training == variants.TWO_PHASE:
        run.phase_one, run.agent_steps, run.seconds = variants.phase_one(
            policy, lambda task, seed: subtask_env(spec, task, seed), spec.phase_one_periods, phase_one_seed(spec))
    if spec.budget:
        yield from _train_for_budget(run)
    else:
        yield from _train_for_periods(run)
    yield JOIN
    return run.result()


class _Run:
    """What a run's plan accumulates: its rows (in blocks, one per flown episode or evaluation point, in plan
    order: an evaluation fills its blocks while the run trains on), where training stands, the tasks it flew."""

    def __init__(self, spec: CrowdSpec, env: Any, seeds: dict, policy: Any, probe: Any) -> None:
        self.spec, self.env, self.seeds, self.policy, self.probe = spec, env, seeds, policy, probe
        self.points = spec.eval_points()
        self.robots, self.teams, self.progress, self.diagnostics, self.phase_one = [], [], [], [], []
        self.train_tasks, self.eval_tasks, self.replay = set(), {}, None
        self.agent_steps, self.seconds, self.periods = 0, 0.0, 0

    def evaluate(self, point: int, frozen: Any, agent_steps: int | None, last: bool, period: int | None = None,
                 seconds: float | None = None) -> Plan:
        """A sub-plan (to :class:`~experiments.flights.Fork`): fly the held-out tasks with ``frozen`` (in
        evaluation mode) as evaluation point ``point``, taken after ``period`` training periods (default: the
        periods done) and ``seconds`` of training (default: the seconds so far). What the point reads of
        training (its progress row, the training diagnostics, which start again) is taken now; the
        evaluation's rows fill their blocks as it flies."""
        spec = self.spec
        head = {"point": point, "period": self.periods if period is None else period,
                "agent_steps": None if spec.checkpoint else agent_steps}
        robots, teams, diagnostics = [], [], []
        self.robots.append(robots)
        self.teams.append(teams)
        trained = self.seconds if seconds is None else seconds
        self.progress.append({**head, "train_seconds": None if spec.checkpoint else trained})
        eval_probe = None
        if self.probe is not None:
            eval_probe = type(self.probe)()
            diagnostics.append({**head, "phase": "train", **self.probe.summary(), **self.probe.tables(frozen)})
            self.probe.clear()
            self.diagnostics.append(diagnostics)
        return self._evaluation(head, frozen, last, eval_probe, robots, teams, diagnostics)

    def _evaluation(self, head: dict, frozen: Any, last: bool, probe: Any, robots: list, teams: list,
                    diagnostics: list) -> Plan:
        spec, seeds = self.spec, self.seeds
        eps = []
        for e, s in enumerate(seeds["eval"]):
            ep = yield Flight(frozen, s, learn=False, record=spec.record and last and e == 0, probe=probe)
            row = {"phase": "eval", **head, "episode": e}
            robots += [{**row, **r} for r in ep.robots]
            teams.append({**row, **ep.team})
            eps.append(ep)
        if probe is not None:
            diagnostics.append({**head, "phase": "eval", **probe.summary()})
        self.eval_tasks[head["point"]] = [task_id(ep.starts, ep.goals) for ep in eps]
        if last and eps[0].positions is not None:
            self.replay = replay(eps[0], seeds)

    def train(self, seed: int, snapshots: tuple[int, ...] = ()) -> Plan:
        """One training period on task ``seed``; returns its episode."""
        self.policy.train(True)
        ep = yield Flight(self.policy, seed, learn=True, probe=self.probe, snapshots=snapshots)
        self.seconds += ep.seconds
        self.agent_steps += sum(r["steps"] for r in ep.robots)
        head = {"phase": "train", "period": self.periods, "episode": self.periods}
        self.robots.append([{**head, **r} for r in ep.robots])
        self.teams.append([{**head, **ep.team}])
        self.train_tasks.add(task_id(ep.starts, ep.goals))
        self.periods += 1
        return ep

    def result(self) -> dict[str, Any]:
        """The run's tables (call once every evaluation has flown: after a :class:`~experiments.flights.Join`)."""
        eval_tasks = self.eval_tasks[max(self.eval_tasks)] if self.eval_tasks else []  # the last point's
        seen = sum(t in self.train_tasks for t in eval_tasks)
        tables = {"robots": _flat(self.robots), "teams": _flat(self.teams), "progress": self.progress}
        if self.diagnostics:
            tables["diagnostics"] = _flat(self.diagnostics)
        if self.phase_one:
            tables["phase_one"] = self.phase_one
        return {"tables": tables, "replay": self.replay,
                "heldout": {"eval_tasks": len(eval_tasks), "seen_in_training": seen}}


def _flat(blocks: list[list]) -> list:
    return [row for block in blocks for row in block]


def _train_for_periods(run: _Run) -> Plan:
    """Training periods, evaluated after the periods of ``spec.eval_points()``."""
    spec = run.spec
    for p in range(spec.train_periods + 1):
        if p in run.points:
            if spec.train_periods > 0:
                frozen = frozen_copy(run.policy, run.env)
                frozen.probe = None
            else:  # nothing to protect: a fixed policy, a loaded checkpoint or an untrained learner
                frozen = run.policy
                frozen.train(False)
            yield Fork(run.evaluate(run.points.index(p), frozen, run.agent_steps, p == spec.train_periods))
        if p == spec.train_periods:
            break
        yield from run.train(run.seeds["train"][p])


def _train_for_budget(run: _Run) -> Plan:
    """Training periods until their agent-steps reach ``spec.budget``; each evaluation point of the agent-step
    grid is a frozen copy taken at the first step that reaches it (mid-period), flown once its period ends."""
    grid = run.points
    tasks = training_tasks(run.spec)
    done = 0
    while done < len(grid):
        start = run.agent_steps
        ep = yield from run.train(next(tasks), tuple(t - start for t in grid[done:]))
        before = run.seconds - ep.seconds  # the training seconds of the periods before this one
        for steps, seconds, copy_ in ep.snapshots:  # taken during the period just flown
            yield Fork(run.evaluate(done, copy_, start + steps, done == len(grid) - 1, period=run.periods - 1,
                                    seconds=before + seconds))
            done += 1


def _probe(policy: Any) -> Any:
    """A diagnostics probe on the layered learner (None for any other policy)."""
    if not hasattr(policy, "probe"):
        return None
    from swarmpqa.learning.diagnostics import Probe

    policy.probe = Probe()
    return policy.probe
