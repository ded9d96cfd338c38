"""The crowd study: every robot a layered-Q learner, every other robot a moving obstacle to it.

    python -m experiments.crowd --agents 8                      # the default study (minutes on 2 cores)
    python -m experiments.crowd --agents 1,2,4,8,16,32          # congestion sweep
    python -m experiments.crowd --strategies pqa,ra,boltzmann,epsilon_greedy,pqa_all,pqa_fixed
    python -m experiments.crowd --policy layered,apf,orca,dqn   # any registered policy, same study
    python -m experiments.crowd --backend ray [--address HOST:PORT]

A *run* is one (policy, strategy, scenario, density, agent count, seed): the swarm trains for
``--train-periods`` periods on one map (each period: new starts and goals on the kept map, every robot
learning at once), then flies ``--eval-episodes`` greedy episodes (``policy.train(False)``, no learning).
The map derives (``numpy.random.SeedSequence``) from (scenario, density, seed), every period's starts and
goals, the evaluation episodes and the learner's seed from (scenario, density, agent count, seed); never
from the policy or strategy, so every strategy meets the same maps and the same tasks (comparisons are
paired over seeds) and every agent count of a sweep the same maps.
Fixed policies (random, apf, orca) skip the training phase.

Outputs in the run directory (``runs/crowd`` unless ``--out``): ``config.json``, tidy CSV tables, PNG
figures, a GIF and ``summary.md`` (see :mod:`experiments.crowd_report`); ``runs/`` holds one result file
per finished run, so rerunning the same command skips what is done.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from experiments import cli
from experiments.episodes import run_episode
from experiments.report import git_revision
from experiments.runner import BACKENDS, derive_seeds, execute

EXPERIMENT = "crowd"
FIXED_POLICIES = frozenset({"random", "apf", "orca"})
SCENARIOS = ("random", "circle_swap", "corridor", "doorway")
DEFAULT = {"seeds": 5, "train_periods": 150, "eval_episodes": 10, "max_steps": 400}
QUICK = {"seeds": 1, "train_periods": 2, "eval_episodes": 1, "max_steps": 60}


@dataclass(frozen=True)
class CrowdSpec:
    """One run of the study (see the module docstring); ``record`` keeps the first evaluation episode's
    positions and actions for the trajectory picture and the GIF."""

    policy: str
    strategy: str
    scenario: str
    density: float
    n_agents: int
    seed: int
    train_periods: int
    eval_episodes: int
    max_steps: int
    record: bool = False

    def __post_init__(self) -> None:
        cli.policy_options(self.policy, self.strategy)  # raises on a bad strategy
        checks = [
            ("scenario", self.scenario in SCENARIOS, f"must be one of {SCENARIOS}"),
            ("density", 0.0 <= self.density <= 0.5, "must be in [0, 0.5]"),
            ("n_agents", isinstance(self.n_agents, int) and self.n_agents >= 1, "must be an int >= 1"),
            ("seed", isinstance(self.seed, int) and self.seed >= 0, "must be an int >= 0"),
            (
                "train_periods",
                isinstance(self.train_periods, int) and self.train_periods >= 0,
                "must be an int >= 0",
            ),
            (
                "eval_episodes",
                isinstance(self.eval_episodes, int) and self.eval_episodes >= 1,
                "must be an int >= 1",
            ),
            ("max_steps", isinstance(self.max_steps, int) and self.max_steps >= 1, "must be an int >= 1"),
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
    """Every seed of a run, never from policy or strategy: the map from (scenario, density, seed), so the
    congestion sweep puts 1 to 32 robots on the same maps; tasks and learner also from the agent count."""
    (map_seed,) = derive_seeds(EXPERIMENT, "map", spec.scenario, spec.density, spec.seed, n=1)
    learner_seed, train_seed, eval_seed = derive_seeds(
        EXPERIMENT, spec.scenario, spec.density, spec.n_agents, spec.seed, n=3
    )
    train = np.random.default_rng(train_seed).integers(0, 2**31 - 1, size=spec.train_periods)
    ev = np.random.default_rng(eval_seed).integers(0, 2**31 - 1, size=spec.eval_episodes)
    return {
        "map": map_seed,
        "learner": learner_seed,
        "train": [int(s) for s in train],
        "eval": [int(s) for s in ev],
    }


def run_crowd(spec: CrowdSpec) -> dict[str, Any]:
    """Train the swarm, evaluate it greedily; return tidy per-robot and per-team rows (and a replay).

    A pure function of ``spec`` (no timings inside: the runner records those beside the result), so any
    backend, process or order gives the same result.
    """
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
        ep = run_episode(
            env, policy, seed=s, options={"keep_map": True}, learn=False, record=spec.record and e == 0
        )
        robots += [{"phase": "eval", "episode": e, **r} for r in ep.robots]
        teams.append({"phase": "eval", "episode": e, **ep.team})
        if ep.positions is not None:
            replay = {
                "map_seed": seeds["map"],
                "eval_seed": s,
                "goals": ep.goals.tolist(),
                "positions": np.round(ep.positions, 2).tolist(),
                "actions": ep.actions.tolist(),
                "done_at": ep.done_at.tolist(),
            }
    return {"tables": {"robots": robots, "teams": teams}, "replay": replay}


# ---------------------------------------------------------------------------------------- command line
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m experiments.crowd",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    strategies = sorted(cli.LAYERED_STRATEGIES)
    p.add_argument(
        "--agents",
        type=cli.list_of(int, "agent count", lo=1, hi=256),
        default=[8],
        help="robots per world, comma-separated for a congestion sweep (default 8)",
    )
    p.add_argument(
        "--policy",
        type=cli.list_of(str, "policy"),
        default=[cli.LAYERED],
        help="registered policies, comma-separated (default layered); 'layered' expands over --strategies",
    )
    p.add_argument(
        "--strategies",
        type=cli.list_of(str, "strategy", choices=strategies),
        default=["pqa", "ra"],
        help=f"strategies of the layered learner, from {', '.join(strategies)} (default pqa,ra)",
    )
    p.add_argument(
        "--scenario",
        type=cli.list_of(str, "scenario", choices=SCENARIOS),
        default=["random"],
        help=f"from {', '.join(SCENARIOS)}, comma-separated (default random)",
    )
    p.add_argument(
        "--densities",
        type=cli.list_of(float, "density", lo=0.0, hi=0.5),
        default=[0.1, 0.2],
        help="obstacle densities, comma-separated (default 0.1,0.2)",
    )
    p.add_argument(
        "--seeds",
        type=cli.bounded_int(1, 1000),
        default=None,
        help=f"seeds (maps and learners) per setting (default {DEFAULT['seeds']})",
    )
    p.add_argument(
        "--train-periods",
        type=cli.bounded_int(0, 1_000_000),
        default=None,
        help=f"training periods per run (default {DEFAULT['train_periods']})",
    )
    p.add_argument(
        "--eval-episodes",
        type=cli.bounded_int(1, 100_000),
        default=None,
        help=f"greedy evaluation episodes per run (default {DEFAULT['eval_episodes']})",
    )
    p.add_argument(
        "--max-steps",
        type=cli.bounded_int(1, 1_000_000),
        default=None,
        help=f"step limit of one episode (default {DEFAULT['max_steps']})",
    )
    p.add_argument("--quick", action="store_true", help=f"tiny budget for smoke tests: {QUICK}")
    p.add_argument(
        "--out", default=None, help="run directory (default runs/crowd under the working directory)"
    )
    p.add_argument(
        "--workers",
        type=cli.bounded_int(1, 512),
        default=cli.default_workers(),
        help="local worker processes, or local Ray CPUs (default: the CPUs available)",
    )
    p.add_argument("--backend", choices=BACKENDS, default="process", help="process pool (default) or ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--no-gif", action="store_true", help="skip the GIF of an evaluation episode")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.fill_budget(args, QUICK if args.quick else DEFAULT)
    from swarmpqa.policy import registered_policies

    known = registered_policies()
    for name in args.policy:
        if name not in known:
            parser.error(f"--policy: unknown policy {name!r}; registered: {', '.join(known)}")
    if args.address and args.backend != "ray":
        parser.error("--address needs --backend ray")
    try:
        make_specs(args)
    except ValueError as err:  # e.g. more robots than the free space allows
        parser.error(str(err))
    return args


def make_specs(args: argparse.Namespace) -> list[CrowdSpec]:
    """Every run of the study; seed 0 of each setting records its first evaluation episode."""
    from swarmpqa.config import config_from_kwargs

    methods = [
        (p, s) for p in args.policy for s in (args.strategies if p == cli.LAYERED else [cli.NO_STRATEGY])
    ]
    specs = []
    for scen in args.scenario:
        for d in args.densities:
            for n in args.agents:
                config_from_kwargs(n_agents=n, obstacle_density=d, scenario=scen, max_steps=args.max_steps)
                for seed in range(args.seeds):
                    for pol, strat in methods:
                        periods = 0 if pol in FIXED_POLICIES else args.train_periods
                        specs.append(
                            CrowdSpec(
                                pol,
                                strat,
                                scen,
                                float(d),
                                int(n),
                                seed,
                                periods,
                                args.eval_episodes,
                                args.max_steps,
                                record=seed == 0,
                            )
                        )
    return specs


def main(argv: list[str] | None = None) -> int:
    cli.limit_threads()
    args = parse_args(argv)
    out = cli.out_dir(args.out, EXPERIMENT)
    specs = make_specs(args)
    from experiments import crowd_report

    crowd_report.write_run_config(out, args, specs)
    t0 = time.perf_counter()
    records = execute(
        specs,
        run_crowd,
        out,
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        desc="crowd runs",
        progress=not args.no_progress,
        provenance={"git": git_revision()["commit"]},
    )
    summary = crowd_report.build_report(out, records, args)
    print(crowd_report.terminal_table(summary))
    print(f"finished {len(records)} runs in {time.perf_counter() - t0:.0f} s; report: {out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
