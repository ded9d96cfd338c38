"""The crowd study's run spec, its env and its seeds: what one run is, nothing about how it is reported.

A *run* is one (policy, strategy, scenario, density, agent count, seed). Every seed derives
(``numpy.random.SeedSequence``) from the setting, never from the policy or strategy: the map from
(scenario, density, seed), so every agent count of a sweep meets the same maps; the training tasks, the
held-out evaluation tasks and the learner's seed from (scenario, density, agent count, seed). Every
strategy therefore meets the same maps and tasks, and comparisons pair up over seeds.

Training tasks are one stream per setting and seed (:func:`training_tasks`): the layered learner's
period ``p`` flies task ``p`` of it, and a policy trained on the batched env (:func:`trained_policies`) takes the
tasks in the same order, world episode by world episode, as far as its budget goes. No task of the
stream is an evaluation task.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments import cli, variants
from experiments.runner import derive_seeds
from policies.training import trainable
from swarmpqa.masks import MASKS

EXPERIMENT = "crowd"
FIXED_POLICIES = frozenset({"random", "apf", "orca", "prior"})
# the layered learner under its registered names: it has its own shield, so no mask applies to it
LAYERED_POLICIES = frozenset({cli.LAYERED, "layered_pqa", "layered_ra", "prior"})


def trained_policies() -> frozenset[str]:
    """The registered policies trained on the batched env for a budget of agent-steps (those with a trainer;
    read from the registry when asked, so a policy registered after this import counts too)."""
    return frozenset(trainable())

SCENARIOS = ("random", "circle_swap", "corridor", "doorway")
_SEED_HI = 2**31 - 1


def _check_int(spec: Any, name: str, lo: int) -> tuple[str, bool, str]:
    v = getattr(spec, name)
    return name, isinstance(v, int) and not isinstance(v, bool) and v >= lo, f"must be an int >= {lo}"


@dataclass(frozen=True)
class CrowdSpec:
    """One run of the study.

    The swarm trains for ``train_periods`` periods on one map (each period: new starts and goals on the
    kept map, every robot learning at once); before the first period, every ``eval_every`` periods and
    after the last, a frozen copy of the policy flies the ``eval_episodes`` held-out evaluation tasks
    greedily (``policy.train(False)``, no learning). Fixed policies (``FIXED_POLICIES``) have
    ``train_periods = 0`` and one evaluation. ``record`` keeps the final evaluation's first episode
    (positions and actions) for the trajectory picture and the GIF. ``strategy`` is stored in its
    canonical spelling (``random`` becomes ``ra``).

    A policy of :func:`trained_policies` trains instead for ``train_steps`` agent-steps on ``train_worlds``
    worlds of the batched env, all on the run's map (``train_periods = 0``), and is evaluated the same
    way after every ``eval_every_steps`` agent-steps (at the first update at or after each point), and
    at the end, training on ``device`` (a torch device name; ``""``: the trainer's default, the CPU) with
    the hyper-parameters ``trainer_options`` (``KEY=VALUE,...`` over the trainer's defaults). With
    ``checkpoint`` (the path of a saved policy, ``checkpoint_sha`` its fingerprint) it is not trained: the
    saved policy is evaluated once.

    The layered learner's variant (:mod:`experiments.variants`): ``training`` ``online`` or
    ``two_phase`` (then ``phase_one_periods`` periods in each sub-task world of :func:`subtask_env`
    before the ``train_periods``, and ``phase_two`` ``fine_tune`` or ``frozen``), and ``learner``, config
    overrides in canonical text.

    With ``budget`` > 0 (then ``train_periods`` is 0) the layered learner trains for ``budget`` agent-steps
    instead (periods until their agent-steps reach it, the last one flown to its end), and is evaluated at
    the agent-step grid of :func:`eval_steps` -- after 128, 256, ... agent-steps and at the budget, each
    taken by a frozen copy at the first step that reaches the count, mid-period if need be -- so that the
    first evaluations fall where learning happens.
    """

    policy: str
    strategy: str
    scenario: str
    density: float
    n_agents: int
    seed: int
    train_periods: int
    eval_episodes: int
    max_steps: int
    eval_every: int = 10
    record: bool = False
    train_steps: int = 0
    eval_every_steps: int = 0
    train_worlds: int = 0
    checkpoint: str = ""
    checkpoint_sha: str = ""
    training: str = variants.ONLINE
    phase_one_periods: int = 0
    phase_two: str = variants.FINE_TUNE
    learner: str = ""
    budget: int = 0
    mask: str = ""
    device: str = ""
    trainer_options: str = ""

    def __post_init__(self) -> None:
        _, strategy = cli.canonical_method(self.policy, self.strategy)  # raises on a bad strategy
        object.__setattr__(self, "strategy", strategy)
        trained = trained_policies()
        checks = [
            ("scenario", self.scenario in SCENARIOS, f"must be one of {SCENARIOS}"),
            ("density", 0.0 <= self.density <= 0.5, "must be in [0, 0.5]"),
            _check_int(self, "n_agents", 1),
            _check_int(self, "seed", 0),
            _check_int(self, "train_periods", 0),
            _check_int(self, "eval_episodes", 1),
            _check_int(self, "max_steps", 1),
            _check_int(self, "eval_every", 0),
            *(_check_int(self, name, 0) for name in ("train_steps", "eval_every_steps", "train_worlds")),
            ("checkpoint", isinstance(self.checkpoint, str) and (not self.checkpoint or self.policy in trained),
             f"must be a path of a saved policy of {sorted(trained)}, or ''"),
            *variants.check(self.policy, self.training, self.phase_one_periods, self.phase_two, self.learner,
                            cli.LAYERED),
            _check_int(self, "budget", 0),
            ("mask", self.mask in ("", *MASKS) and not (self.mask and self.policy in LAYERED_POLICIES),
             f"must be '' or one of {MASKS}, for a policy other than the layered learner (it has its own shield)"),
        ]
        if self.budget:
            checks += [("budget", self.policy == cli.LAYERED and not self.checkpoint,
                        "(agent-steps of training) applies to the layered learner only"),
                       ("train_periods", self.train_periods == 0, "must be 0 when a budget of agent-steps is set")]
        checks.append(("trainer_options", isinstance(self.trainer_options, str) and (
            not self.trainer_options or self.trains_on_steps), "(the trainer's KEY=VALUE hyper-parameters) apply to "
                       f"{sorted(trained)} trained in the run only"))
        checks.append(("device", isinstance(self.device, str) and (not self.device or self.trains_on_steps),
                       f"(a torch device name, '' for the trainer's default) applies to {sorted(trained)} trained in "
                       "the run only"))
        if self.trains_on_steps:
            checks += [("train_periods", self.train_periods == 0, "must be 0 for a policy trained in agent-steps"),
                       _check_int(self, "train_steps", 1), _check_int(self, "eval_every_steps", 1),
                       _check_int(self, "train_worlds", 1)]
        elif self.train_steps or self.eval_every_steps or self.train_worlds:
            checks.append(("train_steps", False, "(and eval_every_steps, train_worlds) apply only to "
                                                 f"{sorted(trained)} trained in the run"))
        for name, ok, msg in checks:
            if not ok:
                raise ValueError(f"CrowdSpec.{name} {msg}, got {getattr(self, name)!r}")

    @property
    def trains_on_steps(self) -> bool:
        """True for a policy trained in the run on the batched env for ``train_steps`` agent-steps."""
        return self.policy in trained_policies() and not self.checkpoint

    @property
    def method(self) -> str:
        """``"layered:pqa"`` for the learner with a strategy, ``"mappo:NAME"`` for the saved policy in folder
        ``NAME``, else the policy name."""
        return method_name(self.policy, self.strategy, self.checkpoint,
                           variants.suffix(self.training, self.phase_two, self.learner), self.mask)

    def label(self) -> str:
        method = re.sub(r"[^\w.+-]+", "-", self.method)
        return f"{method}-{self.scenario}-d{self.density:g}-n{self.n_agents}-s{self.seed}"

    def eval_points(self) -> list[int]:
        """When the greedy policy is evaluated: after 0, every ``eval_every`` (0: after 1, 2, 4, 8, ... -- a
        doubling schedule, dense where learning is fast) and all training periods, or, for a policy trained in
        agent-steps, after 0, every ``eval_every_steps`` and ``train_steps`` agent-steps."""
        if self.trains_on_steps:
            return sorted({*range(0, self.train_steps, self.eval_every_steps), self.train_steps})
        if self.budget:
            return eval_steps(self.budget)
        return eval_periods(self.train_periods, self.eval_every)


def trainer_options(spec: CrowdSpec) -> dict[str, Any]:
    """The options a run hands its trainer: ``spec.trainer_options`` parsed, and ``device`` when set."""
    out = {}
    for item in filter(None, spec.trainer_options.split(",")):
        key, _, text = item.partition("=")
        out[key] = variants.literal(text)
    return {**out, **({"device": spec.device} if spec.device else {})}


def eval_periods(train_periods: int, eval_every: int) -> list[int]:
    """The evaluation points of :meth:`CrowdSpec.eval_points` for a policy trained in periods."""
    if eval_every == 0:
        return sorted({0, *(2**i for i in range(max(train_periods, 1).bit_length()) if 2**i < train_periods),
                       train_periods})
    return sorted({*range(0, train_periods, eval_every), train_periods})


EVAL_START = 128  # the first evaluation after the untrained one, in agent-steps (a few steps of a swarm)


def eval_steps(budget: int) -> list[int]:
    """The agent-step grid of a budget: :data:`EVAL_START`, doubling while below ``budget``, then the budget
    (dense early, where the greedy policy changes most). No evaluation before training: the untrained
    learner's greedy choice is a uniform tie-break, the same for every strategy."""
    grid = []
    t = EVAL_START
    while t < budget:
        grid.append(t)
        t *= 2
    return grid + ([budget] if budget else [])


def eval_schedule(eval_every: int) -> str:
    """The evaluation schedule in words, for captions and summaries."""
    if eval_every == 0:
        return "after 0, 1, 2, 4, 8, ... training periods (doubling) and after the last"
    return f"before the first training period, every {eval_every} periods and after the last"


def method_name(policy: str, strategy: str, checkpoint: str = "", variant: str = "", mask: str = "") -> str:
    """The method column: ``layered:pqa``, ``mappo``, or ``mappo:NAME`` for a checkpoint in folder ``NAME``;
    a learner variant's suffix (:func:`experiments.variants.suffix`) follows, as in ``layered:pqa+two_phase``,
    and a mask's, as in ``apf+shield``."""
    tail = f"+{mask}" if mask else ""
    if checkpoint:
        return f"{policy}:{Path(checkpoint).name}{tail}"
    return (policy if strategy == cli.NO_STRATEGY else f"{policy}:{strategy}") + variant + tail


def unmasked(method: str) -> str:
    """``method`` without its mask suffix (``apf+shield`` -> ``apf``)."""
    for mask in MASKS:
        if method.endswith(f"+{mask}"):
            return method[: -len(mask) - 1]
    return method


def env_options(spec: CrowdSpec) -> dict[str, Any]:
    """The flat env options of a run."""
    return {
        "n_agents": spec.n_agents,
        "obstacle_density": spec.density,
        "scenario": spec.scenario,
        "max_steps": spec.max_steps,
    }


def make_env(spec: CrowdSpec, render_mode: str | None = None):
    from swarmpqa.env import parallel_env

    return parallel_env(render_mode=render_mode, **env_options(spec))


def subtask_env(spec: CrowdSpec, subtask: str, seed: int):
    """Phase one's world for ``subtask`` (its own map at every reset, the run's step limit): ``goal`` an
    open field with the run's robots; ``static`` one robot among obstacles of the run's density;
    ``dynamic`` the run's robots (at least two) swapping places across an obstacle-free ring, so that
    they meet."""
    from swarmpqa.env import parallel_env

    worlds = {"goal": (spec.n_agents, 0.0, "random"), "static": (1, spec.density, "random"),
              "dynamic": (max(2, spec.n_agents), 0.0, "circle_swap")}
    n, density, scenario = worlds[subtask]
    return parallel_env(n_agents=n, obstacle_density=density, scenario=scenario, max_steps=spec.max_steps)


def phase_one_seed(spec: CrowdSpec) -> int:
    """The seed of phase one (its worlds' maps and tasks), derived from the setting and seed like the rest."""
    (seed,) = derive_seeds(EXPERIMENT, "phase_one", spec.scenario, spec.density, spec.n_agents, spec.seed, n=1)
    return int(seed)


def _seeds(spec: CrowdSpec) -> tuple[int, int, int, int]:
    (map_seed,) = derive_seeds(EXPERIMENT, "map", spec.scenario, spec.density, spec.seed, n=1)
    learner_seed, train_seed, eval_seed = derive_seeds(
        EXPERIMENT, spec.scenario, spec.density, spec.n_agents, spec.seed, n=3
    )
    return map_seed, learner_seed, train_seed, eval_seed


def _eval_seeds(spec: CrowdSpec, eval_seed: int) -> list[int]:
    ev: list[int] = []
    rng = np.random.default_rng(eval_seed)
    while len(ev) < spec.eval_episodes:
        s = int(rng.integers(0, _SEED_HI))
        if s not in ev:
            ev.append(s)
    return ev


def training_tasks(spec: CrowdSpec) -> Iterator[int]:
    """The run's stream of training-task seeds (reset seeds on the kept map), without end: the same for
    every method of a setting and seed, evaluation seeds left out."""
    _, _, train_seed, eval_seed = _seeds(spec)
    held_out = set(_eval_seeds(spec, eval_seed))
    rng = np.random.default_rng(train_seed)
    while True:
        s = int(rng.integers(0, _SEED_HI))
        if s not in held_out:
            yield s


def run_seeds(spec: CrowdSpec) -> dict[str, Any]:
    """Every seed of a run (see the module docstring): ``train`` holds the first ``train_periods`` tasks of
    :func:`training_tasks`. The evaluation tasks' reset seeds never equal a training task's, so no
    evaluation task is drawn from a training seed."""
    map_seed, learner_seed, _, eval_seed = _seeds(spec)
    tasks = training_tasks(spec)
    train = [next(tasks) for _ in range(spec.train_periods)]
    return {"map": map_seed, "learner": learner_seed, "train": train, "eval": _eval_seeds(spec, eval_seed)}
