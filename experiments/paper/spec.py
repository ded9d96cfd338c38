"""The paper reproduction's run spec, its env and its seeds.

Protocol (section IV, as we read it): a 600 x 400 world with obstacles at 10 % and 20 % area density;
five *start points* per world; 200 training periods per start point; a period ends at the goal, at a
collision or after 5000 steps; the start is moved farther from the goal period by period (curriculum).

What a *start point* is here: an independent training task on the world's map, with its own goal and a
fresh learner. Its periods keep the map and the goal (reset options ``keep_map`` and ``goals``) and place
the start about ``start_distance`` from the goal, in a random direction (the env's ``start_distance``
reset option, drawn around the given goal on its free space), growing linearly from ``first_distance`` to
``final_distance`` over the first ``ramp`` fraction of the periods, then held there. Before the first
period, every ``eval_every`` periods and after the last, a frozen copy of the learner flies
``eval_episodes`` held-out greedy periods from the final distance (starts drawn from seeds no training
period uses), the same ones at every evaluation point and for every strategy.

Seeds: a *seed* is one replicate world. The map, the goals, every period's start and the learner's own
seed derive (``numpy.random.SeedSequence``) from (density, seed, start point) only, never from the
strategy, so every strategy meets exactly the same maps, goals and start sequence: the comparison is
paired.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from experiments import cli, variants
from experiments.runner import derive_seeds
from swarmpqa import validation as check

EXPERIMENT = "paper"
_SEED_HI = 2**31 - 1
# the paper's sensing (5 rays over the front 180 degrees, 2 at the rear sides; eq. 1 over the front 5) and
# the other named layout, kept as an arm of the study
SENSOR_LAYOUT = "paper"
OTHER_LAYOUT = "front"
# the default arm's learner: the learner as published (LayeredQConfig.paper()); "" is the engineered learner
PAPER_LEARNER = "preset=paper"


@dataclass(frozen=True)
class PaperSpec:
    """One run: one learner trained from one start point of one world.

    Fields (all validated): ``strategy`` (a name of the layered learner's strategy vocabulary, stored in
    its canonical spelling), ``density`` (obstacle area fraction), ``seed`` (world replicate),
    ``start_point`` (task index on that world), ``periods`` (training periods), ``max_steps`` (step limit
    of a period), ``first_distance``/``final_distance`` (curriculum start-goal distances, world units),
    ``ramp`` (fraction of the periods over which the distance grows), ``eval_every`` (training periods
    between greedy evaluations), ``eval_episodes`` (held-out greedy periods per evaluation),
    ``eval_max_steps`` (step limit of a greedy period: a greedy path that has not arrived by then is
    looping), ``policy`` (registry name of the learner); the learner's arm: ``sensor_layout`` (``paper``:
    5 rays over the front 180 degrees and 2 at the rear sides, the default; ``front``: all 7 over the front),
    ``training`` (``two_phase``, the default: goal approach and static avoidance first in their own
    sub-task worlds for ``phase_one_periods`` periods each, then the curriculum with the coordinator
    learning and the behaviours fine-tuned or ``frozen`` by ``phase_two``; or ``online``) and ``learner``
    (config overrides in canonical text, :mod:`experiments.variants`).
    """

    strategy: str
    density: float
    seed: int
    start_point: int
    periods: int = 200
    max_steps: int = 5000
    first_distance: float = 40.0
    final_distance: float = 300.0
    ramp: float = 0.5
    eval_every: int = 25
    eval_episodes: int = 2
    eval_max_steps: int = 1000
    policy: str = cli.LAYERED
    sensor_layout: str = SENSOR_LAYOUT
    training: str = variants.TWO_PHASE
    phase_one_periods: int = 50
    phase_two: str = variants.FINE_TUNE
    learner: str = PAPER_LEARNER

    def __post_init__(self) -> None:
        _, strategy = cli.canonical_method(self.policy, self.strategy)  # raises on an unknown strategy
        object.__setattr__(self, "strategy", strategy)
        check.each(self, "PaperSpec", ("density",), check.number, lo=0, hi=0.5)
        check.each(self, "PaperSpec", ("seed", "start_point"), check.integer, lo=0)
        check.each(self, "PaperSpec", ("periods", "max_steps", "eval_every", "eval_episodes", "eval_max_steps"),
                   check.integer, lo=1)
        check.each(self, "PaperSpec", ("ramp",), check.number, lo=0, hi=1)
        check.each(self, "PaperSpec", ("sensor_layout",), check.choice, options=(SENSOR_LAYOUT, OTHER_LAYOUT))
        checks = [
            ("first_distance", 0 < self.first_distance <= self.final_distance, "must be > 0 and <= final_distance"),
            ("final_distance", self.final_distance < 600.0, "must be below the arena width"),
            *variants.check(self.policy, self.training, self.phase_one_periods, self.phase_two, self.learner,
                            cli.LAYERED),
        ]
        for name, ok, msg in checks:
            if not ok:
                raise ValueError(f"PaperSpec.{name} {msg}, got {getattr(self, name)!r}")

    @property
    def arm(self) -> str:
        """The strategy and how this arm differs from the study's default (:func:`arm_name`)."""
        return arm_name(self.strategy, self.sensor_layout, self.training, self.phase_two, self.learner)

    def label(self) -> str:
        arm = re.sub(r"[^\w.+-]+", "-", self.arm)
        return f"{arm}-d{self.density:g}-s{self.seed}-p{self.start_point}"

    def eval_points(self) -> list[int]:
        """The training periods after which the greedy policy is evaluated: 0, every ``eval_every``, last."""
        return sorted({*range(0, self.periods, self.eval_every), self.periods})

    def distance(self, period: int) -> float:
        """The curriculum: start-goal distance of training period ``period`` (0-based)."""
        n_ramp = max(1, round(self.ramp * self.periods))
        if n_ramp == 1:
            return float(self.final_distance)
        frac = min(1.0, period / (n_ramp - 1))
        return float(self.first_distance + frac * (self.final_distance - self.first_distance))


def arm_name(strategy: str, sensor_layout: str = SENSOR_LAYOUT, training: str = variants.TWO_PHASE,
             phase_two: str = variants.FINE_TUNE, learner: str = PAPER_LEARNER) -> str:
    """``pqa`` for the default arm (the learner as published); ``pqa[engineered]`` for the engineered
    learner; ``pqa+online``, ``pqa+frozen``, ``pqa[sensor_layout=front]``, ``pqa[rank_rule=bisector]`` (and
    combinations) for the arms that change one thing of the default."""
    out = strategy
    if training == variants.ONLINE:
        out += "+online"
    elif phase_two == variants.FROZEN:
        out += "+frozen"
    extra = [f"sensor_layout={sensor_layout}"] if sensor_layout != SENSOR_LAYOUT else []
    if learner == "":
        extra.append("engineered")
    elif learner != PAPER_LEARNER:
        extra += [t for t in learner.split(",") if t != PAPER_LEARNER]
    return out + (f"[{','.join(extra)}]" if extra else "")


def base_arm(arm: str) -> str:
    """The strategy of an arm: ``pqa`` for ``pqa+online`` or ``pqa[rank_rule=bisector]``."""
    return re.split(r"[+\[]", arm, maxsplit=1)[0]


def make_env(spec: PaperSpec, max_steps: int | None = None):
    """The single-robot world of the paper at ``spec.density`` (periods of ``spec.max_steps`` steps)."""
    from swarmpqa.env import parallel_env

    steps = spec.max_steps if max_steps is None else max_steps
    return parallel_env(n_agents=1, obstacle_density=spec.density, scenario="random", max_steps=steps,
                        sensor_layout=spec.sensor_layout)


def subtask_env(spec: PaperSpec, subtask: str, seed: int):
    """Phase one's world for ``subtask``: ``goal`` an open field, ``static`` the paper's world at the run's
    density (a new map at every reset); one robot, the run's sensing, and the greedy periods' step limit
    (``eval_max_steps``): phase one is our reading of the paper's Fig. 1-2, not its protocol, and a sub-task
    period that has not arrived by then is looping (with the paper's never-fading prior, PQA circles an open
    field until the limit, so a 5,000-step limit made phase one the study's largest cost)."""
    from swarmpqa.env import parallel_env

    density = spec.density if subtask == "static" else 0.0
    return parallel_env(n_agents=1, obstacle_density=density, scenario="random", max_steps=spec.eval_max_steps,
                        sensor_layout=spec.sensor_layout)


def task_seeds(spec: PaperSpec) -> dict[str, Any]:
    """Every seed of a run, derived from (density, seed, start point): never from the strategy. The
    evaluation periods' reset seeds never equal a training period's."""
    (map_seed,) = derive_seeds(EXPERIMENT, "map", spec.density, spec.seed, n=1)
    goal_seed, learner_seed, period_seed, eval_seed = derive_seeds(
        EXPERIMENT, "task", spec.density, spec.seed, spec.start_point, n=4
    )
    periods = [int(s) for s in np.random.default_rng(period_seed).integers(0, _SEED_HI, size=spec.periods)]
    taken, ev = set(periods), []
    rng = np.random.default_rng(eval_seed)
    while len(ev) < spec.eval_episodes:
        s = int(rng.integers(0, _SEED_HI))
        if s not in taken:
            taken.add(s)
            ev.append(s)
    (phase_one,) = derive_seeds(EXPERIMENT, "phase_one", spec.density, spec.seed, spec.start_point, n=1)
    return {"map": map_seed, "goal": goal_seed, "learner": learner_seed, "eval": ev, "periods": periods,
            "phase_one": int(phase_one)}


def map_rows(env) -> list[dict[str, Any]]:
    """The env's obstacles as JSON-ready rows (kind, centre, radius, vertices)."""
    rows = []
    for ob in env.world.obstacles:
        verts = None if ob.vertices is None else np.round(np.asarray(ob.vertices, float), 2).tolist()
        rows.append({"kind": ob.kind, "center": np.round(np.asarray(ob.center, float), 2).tolist(),
                     "radius": float(ob.radius), "vertices": verts})
    return rows
