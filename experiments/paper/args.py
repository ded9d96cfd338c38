"""The paper reproduction's command line: flags, budgets, and the list of run specs they mean."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from typing import Any

from experiments import cli, variants
from experiments.paper.spec import OTHER_LAYOUT, PAPER_LEARNER, SENSOR_LAYOUT, PaperSpec

USAGE = """\
    python -m experiments.paper                      # the published protocol, default seeds
    python -m experiments.paper --quick              # a smoke budget (seconds)
    python -m experiments.paper --seeds 5 --workers 2
"""
DEFAULT_STRATEGIES = ("pqa", "ra")
# the arms beside the default one (the learner as published, with the paper's sensing, rank lists and two-phase
# training): the engineered learner (every rule the crowd study measures), and arms that change one thing
ARMS = {"engineered": {"learner": ""}, "layout": {"sensor_layout": OTHER_LAYOUT},
        "bisector": {"learner": "preset=paper,rank_rule=bisector"}, "online": {"training": variants.ONLINE}}
# the engineered learner for both strategies (what each deviation buys, PQA and RA alike); the others for PQA
# only, so that the default run keeps to its budget (RA has no rank rule)
ARM_STRATEGIES = {"engineered": ("pqa", "ra"), "layout": ("pqa",), "bisector": ("pqa",), "online": ("pqa",)}
DEFAULT_ARMS = ("engineered",)  # the others by --arms: each costs another 10 runs per density
DEFAULT_DENSITIES = (0.1, 0.2)
FULL = {"seeds": 5, "periods": 200, "start_points": 3, "max_steps": 5000, "final_distance": 300.0, "eval_every": 25,
        "eval_episodes": 2, "phase_one_periods": 50}
QUICK = {"seeds": 1, "periods": 6, "start_points": 2, "max_steps": 300, "final_distance": 120.0, "eval_every": 2,
         "eval_episodes": 1, "phase_one_periods": 2}
EXECUTION_FLAGS = ("out", "workers", "no_progress")
EVAL_MAX_STEPS = 1000  # a greedy period that has not arrived by then is looping (never above --max-steps)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m experiments.paper",
        description="Reproduce section IV of the paper: PQA vs RA for one robot among static obstacles "
                    "(Fig. 5-7), with the learner as published (LayeredQConfig.paper(): its state, its six actions, "
                    "no safety filter) in the default arm.",
        epilog=USAGE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--quick", action="store_true", help=f"smoke budget for tests: {QUICK}")
    p.add_argument("--seeds", type=cli.bounded_int(1, 1000), default=None,
                   help=f"replicate worlds (maps and learners) per density (default {FULL['seeds']}: the fewest a "
                        "verdict over worlds needs)")
    p.add_argument("--periods", type=cli.bounded_int(1, 100_000), default=None,
                   help="training periods per start point (default 200, as published)")
    p.add_argument("--start-points", type=cli.bounded_int(1, 100), default=None,
                   help=f"start points (independent tasks) per world (default {FULL['start_points']}; the paper has "
                        "5 on its one world per density: more worlds with fewer start points give the verdicts their "
                        "units within the budget)")
    p.add_argument("--max-steps", type=cli.bounded_int(1, 1_000_000), default=None,
                   help="step limit of one period (default 5000, as published)")
    p.add_argument("--final-distance", type=float, default=None,
                   help="start-goal distance the curriculum ends at (default 300)")
    p.add_argument("--eval-every", type=cli.bounded_int(1, 100_000), default=None,
                   help="evaluate the greedy policy on held-out periods every K training periods, and at 0 and at "
                        f"the end (default {FULL['eval_every']})")
    p.add_argument("--eval-episodes", type=cli.bounded_int(1, 1000), default=None,
                   help="held-out greedy periods (from the final distance) per evaluation and start point "
                        f"(default {FULL['eval_episodes']})")
    p.add_argument("--densities", type=cli.list_of(float, "density", lo=0.0, hi=0.5),
                   default=list(DEFAULT_DENSITIES), help="obstacle densities, comma-separated (default 0.1,0.2)")
    p.add_argument("--strategies", type=cli.strategy_list(), default=list(DEFAULT_STRATEGIES),
                   help=f"comma-separated, from {', '.join(cli.STRATEGY_CHOICES)} (default "
                        f"{','.join(DEFAULT_STRATEGIES)})")
    p.add_argument("--training", choices=variants.SCHEDULES, default=variants.TWO_PHASE,
                   help="the default arm's training: two_phase (goal approach and static avoidance first in their "
                        "own sub-task worlds, then the curriculum; default) or online")
    p.add_argument("--phase-one-periods", type=cli.bounded_int(1, 100_000), default=None,
                   help=f"two_phase: periods per sub-task world (default {FULL['phase_one_periods']})")
    p.add_argument("--phase-two", choices=variants.PHASE_TWO, default=variants.FINE_TUNE,
                   help="two_phase: behaviours fine-tuned (default) or frozen while the coordinator learns")
    p.add_argument("--sensor-layout", choices=(SENSOR_LAYOUT, OTHER_LAYOUT), default=SENSOR_LAYOUT,
                   help=f"the default arm's sensing: {SENSOR_LAYOUT} (5 rays over the front 180 degrees, 2 at the "
                        f"rear sides; default) or {OTHER_LAYOUT} (all 7 over the front)")
    p.add_argument("--arms", type=cli.list_of(str, "arm", choices=tuple(ARMS) + ("none",)), default=list(DEFAULT_ARMS),
                   help="arms beside the default (the learner as published, LayeredQConfig.paper()): engineered "
                        "(the crowd study's learner, PQA and RA), and for PQA layout (the other sensor layout), "
                        "bisector (the bisector rank rule), online (online training); 'none' for the default arm "
                        f"only (default {','.join(DEFAULT_ARMS)})")
    p.add_argument("--out", default=None,
                   help="run directory to write or resume (default: a new runs/paper-<hash>-<time>)")
    p.add_argument("--workers", type=cli.bounded_int(1, 512), default=cli.default_workers(),
                   help="local worker processes (default: the CPUs available)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.fill_budget(args, QUICK if args.quick else FULL)
    if not 40.0 <= args.final_distance < 600.0:
        parser.error(f"--final-distance must lie in [40, 600), got {args.final_distance}")
    if "none" in args.arms and len(args.arms) > 1:
        parser.error("--arms: 'none' stands alone")
    if "pqa" not in args.strategies or "ra" not in args.strategies:
        print("note: the verdict compares pqa with ra; include both in --strategies to get it", file=sys.stderr)
    return args


def identity(args: argparse.Namespace) -> dict[str, Any]:
    """The arguments that decide the results (everything but :data:`EXECUTION_FLAGS`)."""
    return {k: v for k, v in sorted(vars(args).items()) if k not in EXECUTION_FLAGS}


def arms(args: argparse.Namespace) -> list[tuple[str, dict[str, Any]]]:
    """``(strategy, arm fields)`` of every arm: the default arm for every strategy, then each of
    ``args.arms`` for its strategies (:data:`ARM_STRATEGIES`) that the run has."""
    base = {"sensor_layout": args.sensor_layout, "training": args.training, "phase_two": args.phase_two,
            "learner": PAPER_LEARNER}
    out = [(s, dict(base)) for s in args.strategies]
    for name in args.arms:
        if name == "none":
            continue
        change = dict(ARMS[name])
        if name == "layout":
            change["sensor_layout"] = OTHER_LAYOUT if args.sensor_layout == SENSOR_LAYOUT else SENSOR_LAYOUT
        if name == "online" and args.training == variants.ONLINE:
            change = {"training": variants.TWO_PHASE}
        out += [(s, {**base, **change}) for s in ARM_STRATEGIES[name] if s in args.strategies]
    for _, fields in out:
        if fields["training"] == variants.TWO_PHASE:
            fields["phase_one_periods"] = args.phase_one_periods
        else:
            fields["phase_two"] = variants.FINE_TUNE
    return out


def make_specs(args: argparse.Namespace) -> list[PaperSpec]:
    first = min(40.0, args.final_distance)
    return [
        PaperSpec(strategy=s, density=float(d), seed=seed, start_point=k, periods=args.periods,
                  max_steps=args.max_steps, first_distance=first, final_distance=args.final_distance,
                  eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                  eval_max_steps=min(EVAL_MAX_STEPS, args.max_steps), **({"phase_one_periods": 0} | fields))
        for d in args.densities
        for seed in range(args.seeds)
        for k in range(args.start_points)
        for s, fields in arms(args)
    ]


def specs_from_config(config: Mapping[str, Any]) -> list[PaperSpec]:
    """The run specs a run directory's ``config.json`` records, after checking that its recorded arguments
    still mean exactly these runs (``ValueError`` naming the first difference otherwise): what a rerun of
    the study from its ``config.json`` runs."""
    from experiments.provenance import recorded_specs

    return [PaperSpec(**r) for r in recorded_specs(config, make_specs)]
