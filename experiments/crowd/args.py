"""The crowd study's command line: flags, budgets, and the list of run specs they mean."""

from __future__ import annotations

import argparse
from typing import Any

from experiments import cli
from experiments.crowd.spec import FIXED_POLICIES, SCENARIOS, CrowdSpec
from experiments.runner import BACKENDS

USAGE = """\
    python -m experiments.crowd --agents 8                      # the default study (minutes on 2 cores)
    python -m experiments.crowd --agents 1,2,4,8,16,32          # congestion sweep
    python -m experiments.crowd --dynamic-avoidance             # the dynamic-avoidance subtask sweep
    python -m experiments.crowd --strategies pqa,ra,boltzmann,epsilon_greedy,pqa_all,pqa_fixed
    python -m experiments.crowd --policy layered,apf,orca,dqn   # any registered policy, same study
    python -m experiments.crowd --backend ray [--address HOST:PORT]
"""
# what the study runs unless a flag says otherwise; --dynamic-avoidance swaps in DYNAMIC and its budget: the
# dynamic-avoidance subtask, robots crossing an obstacle-free ring, 1 to 32 of them
SETTINGS = {"agents": [8], "scenario": ["random", "circle_swap"], "densities": [0.1, 0.2],
            "strategies": ["pqa", "ra"]}
DYNAMIC = {"agents": [1, 2, 4, 8, 16, 32], "scenario": ["circle_swap"], "densities": [0.0],
           "strategies": ["pqa", "ra", "pqa_all"]}
DEFAULT = {"seeds": 5, "train_periods": 150, "eval_episodes": 10, "max_steps": 400, "eval_every": 15}
DYNAMIC_BUDGET = {"seeds": 5, "train_periods": 60, "eval_episodes": 5, "max_steps": 300, "eval_every": 20}
QUICK = {"seeds": 1, "train_periods": 2, "eval_episodes": 1, "max_steps": 60, "eval_every": 1}
# flags that do not change any result: left out of the configuration's identity
EXECUTION_FLAGS = ("out", "workers", "backend", "address", "no_progress", "no_gif")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m experiments.crowd",
        description="The crowd study: every robot a layered-Q learner, every other robot a moving obstacle.",
        epilog=USAGE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    strategies = ", ".join(cli.STRATEGY_CHOICES)
    p.add_argument("--agents", type=cli.list_of(int, "agent count", lo=1, hi=256), default=None,
                   help=f"robots per world, comma-separated for a congestion sweep (default {SETTINGS['agents']})")
    p.add_argument("--policy", type=cli.list_of(str, "policy"), default=[cli.LAYERED],
                   help="registered policies, comma-separated (default layered); 'layered' expands over "
                        "--strategies")
    p.add_argument("--strategies", type=cli.strategy_list(), default=None,
                   help=f"strategies of the layered learner, from {strategies} (default pqa,ra)")
    p.add_argument("--scenario", type=cli.list_of(str, "scenario", choices=SCENARIOS), default=None,
                   help=f"from {', '.join(SCENARIOS)}, comma-separated (default random,circle_swap)")
    p.add_argument("--densities", type=cli.list_of(float, "density", lo=0.0, hi=0.5), default=None,
                   help="obstacle densities, comma-separated (default 0.1,0.2)")
    p.add_argument("--dynamic-avoidance", action="store_true",
                   help=f"the dynamic-avoidance subtask: settings {DYNAMIC} and budget {DYNAMIC_BUDGET} unless given")
    p.add_argument("--seeds", type=cli.bounded_int(1, 1000), default=None,
                   help=f"seeds (maps and learners) per setting (default {DEFAULT['seeds']})")
    p.add_argument("--train-periods", type=cli.bounded_int(0, 1_000_000), default=None,
                   help=f"training periods per run (default {DEFAULT['train_periods']})")
    p.add_argument("--eval-episodes", type=cli.bounded_int(1, 100_000), default=None,
                   help="held-out greedy evaluation tasks per run, flown at every evaluation "
                        f"(default {DEFAULT['eval_episodes']})")
    p.add_argument("--eval-every", type=cli.bounded_int(1, 1_000_000), default=None,
                   help="evaluate the greedy policy on the held-out tasks every K training periods, and at 0 and "
                        f"at the end (default {DEFAULT['eval_every']})")
    p.add_argument("--max-steps", type=cli.bounded_int(1, 1_000_000), default=None,
                   help=f"step limit of one episode (default {DEFAULT['max_steps']})")
    p.add_argument("--quick", action="store_true", help=f"tiny budget for smoke tests: {QUICK}")
    p.add_argument("--out", default=None,
                   help="run directory to write or resume (default: a new runs/crowd-<hash>-<time>)")
    p.add_argument("--workers", type=cli.bounded_int(1, 512), default=cli.default_workers(),
                   help="local worker processes, or local Ray CPUs (default: the CPUs available)")
    p.add_argument("--backend", choices=BACKENDS, default="process", help="process pool (default) or ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--no-gif", action="store_true", help="skip the GIF of an evaluation episode")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.fill_budget(args, DYNAMIC if args.dynamic_avoidance else SETTINGS)
    cli.fill_budget(args, QUICK if args.quick else DYNAMIC_BUDGET if args.dynamic_avoidance else DEFAULT)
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


def identity(args: argparse.Namespace) -> dict[str, Any]:
    """The arguments that decide the results (everything but :data:`EXECUTION_FLAGS`)."""
    return {k: v for k, v in sorted(vars(args).items()) if k not in EXECUTION_FLAGS}


def make_specs(args: argparse.Namespace) -> list[CrowdSpec]:
    """Every run of the study; seed 0 of each setting records its final evaluation's first episode."""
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
                        specs.append(CrowdSpec(pol, strat, scen, float(d), int(n), seed, periods,
                                               args.eval_episodes, args.max_steps, args.eval_every,
                                               record=seed == 0))
    return specs
