"""Reproduce Li, Li & Zhang (2006), section IV: PQA vs RA for one robot among static obstacles (Fig. 5-7).

    python -m experiments.paper                      # the published protocol, default seeds
    python -m experiments.paper --quick              # a smoke budget (seconds)
    python -m experiments.paper --seeds 5 --workers 2 --out runs/paper

Protocol (section IV, as we read it): a 600 x 400 world with obstacles at 10 % and 20 % area density;
five *start points* per world; 200 training periods per start point; a period ends at the goal, at a
collision or after 5000 steps; the start is moved farther from the goal period by period (curriculum).

What a *start point* is here: an independent training task on the world's map, with its own goal and a
fresh learner. Its periods keep the map and the goal (reset options ``keep_map`` and ``goals``) and place
the start about ``start_distance`` from the goal, in a random direction ("to cover more origination
spaces"; the env's ``start_distance`` reset option, drawn around the given goal on its free space), growing
linearly from ``first_distance`` to ``final_distance`` over the first ``ramp`` fraction of the periods, then
held there. After training, one greedy period (``policy.train(False)``) from the final
distance gives the learned path of Fig. 7.

Seeds: a *seed* is one replicate world. The map, the goals, every period's start and the learner's own
seed derive (``numpy.random.SeedSequence``) from (density, seed, start point) only, never from the
strategy, so PQA, RA and the ablations meet exactly the same maps, goals and start sequence: the
comparison is paired. Strategies: ``pqa``, ``ra`` (uniform random selection, the paper's baseline) and
``boltzmann`` (eq. 4 without the prior: separates the prior from the selection rule); any of
:data:`experiments.cli.LAYERED_STRATEGIES` may be given.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from experiments import cli
from experiments.episodes import Episode, run_episode
from experiments.report import git_revision
from experiments.runner import derive_seeds, execute

EXPERIMENT = "paper"
DEFAULT_STRATEGIES = ("pqa", "ra", "boltzmann")
DEFAULT_DENSITIES = (0.1, 0.2)


@dataclass(frozen=True)
class PaperSpec:
    """One run: one learner trained from one start point of one world.

    Fields (all validated): ``strategy`` (a key of ``LAYERED_STRATEGIES``), ``density`` (obstacle area
    fraction), ``seed`` (world replicate), ``start_point`` (task index on that world), ``periods``
    (training periods), ``max_steps`` (step limit of a period), ``first_distance``/``final_distance``
    (curriculum start-goal distances, world units), ``ramp`` (fraction of the periods over which the
    distance grows), ``eval_max_steps`` (step limit of the greedy period after training: a greedy path
    that has not arrived by then is looping), ``policy`` (registry name of the learner).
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
    eval_max_steps: int = 1000
    policy: str = cli.LAYERED

    def __post_init__(self) -> None:
        cli.policy_options(self.policy, self.strategy)  # raises on an unknown strategy
        checks = [
            ("density", 0.0 <= self.density <= 0.5, "must be in [0, 0.5]"),
            ("seed", isinstance(self.seed, int) and self.seed >= 0, "must be an int >= 0"),
            (
                "start_point",
                isinstance(self.start_point, int) and self.start_point >= 0,
                "must be an int >= 0",
            ),
            ("periods", isinstance(self.periods, int) and self.periods >= 1, "must be an int >= 1"),
            ("max_steps", isinstance(self.max_steps, int) and self.max_steps >= 1, "must be an int >= 1"),
            (
                "first_distance",
                0 < self.first_distance <= self.final_distance,
                "must be > 0 and <= final_distance",
            ),
            ("final_distance", self.final_distance < 600.0, "must be below the arena width"),
            ("ramp", 0.0 <= self.ramp <= 1.0, "must be in [0, 1]"),
            ("eval_max_steps", isinstance(self.eval_max_steps, int) and self.eval_max_steps >= 1,
             "must be an int >= 1"),
        ]
        for name, ok, msg in checks:
            if not ok:
                raise ValueError(f"PaperSpec.{name} {msg}, got {getattr(self, name)!r}")

    def label(self) -> str:
        return f"{self.strategy}-d{self.density:g}-s{self.seed}-p{self.start_point}"

    def distance(self, period: int) -> float:
        """The curriculum: start-goal distance of training period ``period`` (0-based)."""
        n_ramp = max(1, round(self.ramp * self.periods))
        if n_ramp == 1:
            return float(self.final_distance)
        frac = min(1.0, period / (n_ramp - 1))
        return float(self.first_distance + frac * (self.final_distance - self.first_distance))


def make_env(spec: PaperSpec, max_steps: int | None = None):
    """The single-robot world of the paper at ``spec.density`` (periods of ``spec.max_steps`` steps)."""
    from swarmpqa.env import parallel_env

    steps = spec.max_steps if max_steps is None else max_steps
    return parallel_env(n_agents=1, obstacle_density=spec.density, scenario="random", max_steps=steps)


def task_seeds(spec: PaperSpec) -> dict[str, Any]:
    """Every seed of a run, derived from (density, seed, start point): never from the strategy."""
    (map_seed,) = derive_seeds(EXPERIMENT, "map", spec.density, spec.seed, n=1)
    goal_seed, learner_seed, period_seed, eval_seed = derive_seeds(
        EXPERIMENT, "task", spec.density, spec.seed, spec.start_point, n=4
    )
    periods = np.random.default_rng(period_seed).integers(0, 2**31 - 1, size=spec.periods)
    return {
        "map": map_seed,
        "goal": goal_seed,
        "learner": learner_seed,
        "eval": eval_seed,
        "periods": [int(s) for s in periods],
    }


def _map_rows(env) -> list[dict[str, Any]]:
    rows = []
    for ob in env.world.obstacles:
        verts = None if ob.vertices is None else np.round(np.asarray(ob.vertices, float), 2).tolist()
        rows.append(
            {
                "kind": ob.kind,
                "center": np.round(np.asarray(ob.center, float), 2).tolist(),
                "radius": float(ob.radius),
                "vertices": verts,
            }
        )
    return rows


def run_paper(spec: PaperSpec) -> dict[str, Any]:
    """Train one learner through the curriculum, then fly one greedy period; return tidy rows."""
    from swarmpqa.policy import make_policy

    seeds = task_seeds(spec)
    env = make_env(spec)
    env.reset(seed=seeds["map"])
    env.reset(seed=seeds["goal"], options={"keep_map": True})
    goal = np.array(env.goals, float, copy=True)  # (1, 2)

    def options_at(distance: float, seed: int) -> dict[str, Any]:
        # the env draws the start (seeded by the period's reset seed) about ``distance`` from the goal
        return {"keep_map": True, "goals": goal, "start_distance": distance}

    name, options = cli.policy_options(spec.policy, spec.strategy)
    policy = make_policy(name, env, seed=seeds["learner"], **options)
    policy.train(True)
    rows, total = [], 0
    for p in range(spec.periods):
        d = spec.distance(p)
        ep = run_episode(
            env,
            policy,
            seed=seeds["periods"][p],
            learn=True,
            options=options_at(d, seeds["periods"][p]),
        )
        total += ep.robots[0]["steps"]
        rows.append({"period": p, "start_distance": d, **_period_row(ep), "cum_steps": total})
    policy.train(False)
    # the same map (built from the same seed; only the step limit differs), for the greedy period
    eval_env = make_env(spec, max_steps=spec.eval_max_steps)
    eval_env.reset(seed=seeds["map"])
    if _map_rows(eval_env) != _map_rows(env):
        raise RuntimeError("the evaluation env did not rebuild the training map from its seed")
    ev = run_episode(
        eval_env,
        policy,
        seed=seeds["eval"],
        learn=False,
        record=True,
        options=options_at(spec.final_distance, seeds["eval"]),
    )
    eval_row = {"start_distance": spec.final_distance, **_period_row(ev)}
    path = np.round(ev.trajectories()[0], 1).tolist()
    return {
        "tables": {"periods": rows, "eval": [eval_row]},
        "path": path,
        "goal": goal[0].tolist(),
        "map": _map_rows(env),
        "train_steps": total,
    }


def _period_row(ep: Episode) -> dict[str, Any]:
    r = {**ep.robots[0], "start_goal_distance": float(np.hypot(*(ep.starts[0] - ep.goals[0])))}
    keys = (
        "start_goal_distance",
        "success",
        "outcome",
        "partner",
        "steps",
        "path_length",
        "shortest_path",
        "path_efficiency",
        "contacts_obstacle",
        "contacts_wall",
        "return",
    )
    return {k: r[k] for k in keys}


# ---------------------------------------------------------------------------------------- command line
FULL = {"seeds": 3, "periods": 200, "start_points": 5, "max_steps": 5000, "final_distance": 300.0}
QUICK = {"seeds": 1, "periods": 6, "start_points": 2, "max_steps": 300, "final_distance": 120.0}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m experiments.paper",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    strategies = sorted(cli.LAYERED_STRATEGIES)
    p.add_argument("--quick", action="store_true", help=f"smoke budget for tests: {QUICK}")
    p.add_argument(
        "--seeds",
        type=cli.bounded_int(1, 1000),
        default=None,
        help=f"replicate worlds (maps and learners) per density (default {FULL['seeds']})",
    )
    p.add_argument(
        "--periods",
        type=cli.bounded_int(1, 100_000),
        default=None,
        help="training periods per start point (default 200, as published)",
    )
    p.add_argument(
        "--start-points",
        type=cli.bounded_int(1, 100),
        default=None,
        help="start points (independent tasks) per world (default 5, as published)",
    )
    p.add_argument(
        "--max-steps",
        type=cli.bounded_int(1, 1_000_000),
        default=None,
        help="step limit of one period (default 5000, as published)",
    )
    p.add_argument(
        "--final-distance",
        type=float,
        default=None,
        help="start-goal distance the curriculum ends at (default 300)",
    )
    p.add_argument(
        "--densities",
        type=cli.list_of(float, "density", lo=0.0, hi=0.5),
        default=list(DEFAULT_DENSITIES),
        help="obstacle densities, comma-separated (default 0.1,0.2)",
    )
    p.add_argument(
        "--strategies",
        type=cli.list_of(str, "strategy", choices=strategies),
        default=list(DEFAULT_STRATEGIES),
        help=f"comma-separated, from {', '.join(strategies)}",
    )
    p.add_argument(
        "--out", default=None, help="run directory (default runs/paper under the working directory)"
    )
    p.add_argument(
        "--workers",
        type=cli.bounded_int(1, 512),
        default=cli.default_workers(),
        help="local worker processes (default: the CPUs available)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.fill_budget(args, QUICK if args.quick else FULL)
    if not 40.0 <= args.final_distance < 600.0:
        parser.error(f"--final-distance must lie in [40, 600), got {args.final_distance}")
    if "pqa" not in args.strategies or "ra" not in args.strategies:
        print(
            "note: the verdict compares pqa with ra; include both in --strategies to get it", file=sys.stderr
        )
    return args


def make_specs(args: argparse.Namespace) -> list[PaperSpec]:
    first = min(40.0, args.final_distance)
    return [
        PaperSpec(
            strategy=s,
            density=float(d),
            seed=seed,
            start_point=k,
            periods=args.periods,
            max_steps=args.max_steps,
            first_distance=first,
            final_distance=args.final_distance,
        )
        for d in args.densities
        for seed in range(args.seeds)
        for k in range(args.start_points)
        for s in args.strategies
    ]


def main(argv: list[str] | None = None) -> int:
    cli.limit_threads()
    args = parse_args(argv)
    out = cli.out_dir(args.out, EXPERIMENT)
    specs = make_specs(args)
    from experiments import paper_report

    paper_report.write_run_config(out, args, specs)
    t0 = time.perf_counter()
    records = execute(specs, run_paper, out, workers=args.workers, desc="paper runs",
                      progress=not args.no_progress, provenance={"git": git_revision()["commit"]})
    summary = paper_report.build_report(out, records, args)
    from experiments.paper_summary import terminal_table

    print(terminal_table(summary))
    print(f"finished {len(records)} runs in {time.perf_counter() - t0:.0f} s; report: {out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
