"""The crowd study's run spec, its env and its seeds: what one run is, nothing about how it is reported.

A *run* is one (policy, strategy, scenario, density, agent count, seed). Every seed derives
(``numpy.random.SeedSequence``) from the setting, never from the policy or strategy: the map from
(scenario, density, seed), so every agent count of a sweep meets the same maps; the training tasks, the
held-out evaluation tasks and the learner's seed from (scenario, density, agent count, seed). Every
strategy therefore meets the same maps and tasks, and comparisons pair up over seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from experiments import cli
from experiments.runner import derive_seeds

EXPERIMENT = "crowd"
FIXED_POLICIES = frozenset({"random", "apf", "orca"})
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

    def __post_init__(self) -> None:
        _, strategy = cli.canonical_method(self.policy, self.strategy)  # raises on a bad strategy
        object.__setattr__(self, "strategy", strategy)
        checks = [
            ("scenario", self.scenario in SCENARIOS, f"must be one of {SCENARIOS}"),
            ("density", 0.0 <= self.density <= 0.5, "must be in [0, 0.5]"),
            _check_int(self, "n_agents", 1),
            _check_int(self, "seed", 0),
            _check_int(self, "train_periods", 0),
            _check_int(self, "eval_episodes", 1),
            _check_int(self, "max_steps", 1),
            _check_int(self, "eval_every", 1),
        ]
        for name, ok, msg in checks:
            if not ok:
                raise ValueError(f"CrowdSpec.{name} {msg}, got {getattr(self, name)!r}")

    @property
    def method(self) -> str:
        """``"layered:pqa"`` for the learner with a strategy, else the policy name."""
        return self.policy if self.strategy == cli.NO_STRATEGY else f"{self.policy}:{self.strategy}"

    def label(self) -> str:
        return (
            f"{self.method.replace(':', '-')}-{self.scenario}-d{self.density:g}-n{self.n_agents}-s{self.seed}"
        )

    def eval_points(self) -> list[int]:
        """The training periods after which the greedy policy is evaluated: 0, every ``eval_every``, last."""
        return sorted({*range(0, self.train_periods, self.eval_every), self.train_periods})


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


def run_seeds(spec: CrowdSpec) -> dict[str, Any]:
    """Every seed of a run (see the module docstring). The evaluation tasks' reset seeds never equal a
    training period's, so no evaluation task is drawn from a training seed."""
    (map_seed,) = derive_seeds(EXPERIMENT, "map", spec.scenario, spec.density, spec.seed, n=1)
    learner_seed, train_seed, eval_seed = derive_seeds(
        EXPERIMENT, spec.scenario, spec.density, spec.n_agents, spec.seed, n=3
    )
    train = [int(s) for s in np.random.default_rng(train_seed).integers(0, _SEED_HI, size=spec.train_periods)]
    taken, ev = set(train), []
    rng = np.random.default_rng(eval_seed)
    while len(ev) < spec.eval_episodes:
        s = int(rng.integers(0, _SEED_HI))
        if s not in taken:
            taken.add(s)
            ev.append(s)
    return {"map": map_seed, "learner": learner_seed, "train": train, "eval": ev}
