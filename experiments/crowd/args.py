"""The crowd study's command line: flags, budgets, and the list of run specs they mean."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from experiments import cli, variants
from experiments.crowd.spec import FIXED_POLICIES, SCENARIOS, TRAINED, CrowdSpec, method_name
from experiments.runner import BACKENDS

USAGE = """\
    python -m experiments.crowd --agents 8                      # the default study (minutes on 2 cores)
    python -m experiments.crowd --agents 1,2,4,8,16,32          # congestion sweep
    python -m experiments.crowd --dynamic-avoidance             # the dynamic-avoidance subtask sweep
    python -m experiments.crowd --strategies pqa,ra,boltzmann,epsilon_greedy,pqa_all,pqa_fixed
    python -m experiments.crowd --policy layered,apf,orca,dqn   # any registered policy, same study
    python -m experiments.crowd --policy layered,mappo,sb3_ppo,dqn --train-steps 40000   # deep MARL trained in each run
    python -m experiments.crowd --policy mappo:runs/crowd-.../checkpoints/mappo-...      # evaluate a saved policy
    python -m experiments.crowd --training online,two_phase     # the paper's two phases against online training
    python -m experiments.crowd --learner shield=false --learner turnaround=any   # ablation arms
    python -m experiments.crowd --backend ray [--address HOST:PORT]
"""
# what the study runs unless a flag says otherwise; --dynamic-avoidance swaps in DYNAMIC and its budget: the
# dynamic-avoidance subtask, robots crossing an obstacle-free ring, 1 to 32 of them
SETTINGS = {"agents": [8], "scenario": ["random", "circle_swap"], "densities": [0.1, 0.2],
            "strategies": ["pqa", "ra"]}
DYNAMIC = {"agents": [1, 2, 4, 8, 16, 32], "scenario": ["circle_swap"], "densities": [0.0],
           "strategies": ["pqa", "ra", "pqa_all"]}
DEFAULT = {"seeds": 5, "train_periods": 64, "eval_episodes": 6, "max_steps": 400, "eval_every": 0,
           "train_steps": 30_000, "train_worlds": 4, "phase_one_periods": 40}
DYNAMIC_BUDGET = {"seeds": 5, "train_periods": 60, "eval_episodes": 5, "max_steps": 300, "eval_every": 20,
                  "train_steps": 30_000, "train_worlds": 4, "phase_one_periods": 20}
QUICK = {"seeds": 1, "train_periods": 2, "eval_episodes": 1, "max_steps": 60, "eval_every": 1,
         "train_steps": 400, "train_worlds": 2, "phase_one_periods": 1}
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
                        f"--strategies; {', '.join(sorted(TRAINED))} train in each run for --train-steps; "
                        "NAME:PATH evaluates the policy saved in folder PATH instead (no training)")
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
    p.add_argument("--eval-every", type=cli.bounded_int(0, 1_000_000), default=None,
                   help="evaluate the greedy policy on the held-out tasks every K training periods, and at 0 and "
                        "at the end; 0: after 1, 2, 4, 8, ... periods (doubling, dense where learning is fast; "
                        "the default)")
    p.add_argument("--max-steps", type=cli.bounded_int(1, 1_000_000), default=None,
                   help=f"step limit of one episode (default {DEFAULT['max_steps']})")
    p.add_argument("--train-steps", type=cli.bounded_int(1, 10**9), default=None,
                   help=f"agent-steps (steps of live robots) each run of {', '.join(sorted(TRAINED))} trains for "
                        f"(default {DEFAULT['train_steps']})")
    p.add_argument("--eval-every-steps", type=cli.bounded_int(1, 10**9), default=None,
                   help="evaluate those policies every N agent-steps, and at 0 and the end (default: as many "
                        "evaluations as the layered learner gets, train-steps x eval-every / train-periods)")
    p.add_argument("--train-worlds", type=cli.bounded_int(1, 4096), default=None,
                   help="worlds of the batched env they train on, all on the run's map, one task per world "
                        f"episode from the run's training tasks (default {DEFAULT['train_worlds']})")
    p.add_argument("--training", type=cli.list_of(str, "training schedule", choices=variants.SCHEDULES),
                   default=[variants.ONLINE],
                   help="training schedules of the layered learner, comma-separated: online (everything learns "
                        "on the full task) and two_phase (each behaviour first in its own sub-task world for "
                        "--phase-one-periods, then the coordinator on the full task); default online")
    p.add_argument("--phase-one-periods", type=cli.bounded_int(1, 1_000_000), default=None,
                   help="two_phase: periods in each sub-task world (goal, static, dynamic) before the "
                        f"--train-periods (default {DEFAULT['phase_one_periods']})")
    p.add_argument("--phase-two", choices=variants.PHASE_TWO, default=variants.FINE_TUNE,
                   help="two_phase: the behaviours keep learning while the coordinator learns (fine_tune, "
                        "default) or stay as phase one left them (frozen)")
    p.add_argument("--learner", action="append", default=[], metavar="KEY=VALUE[,KEY=VALUE]",
                   help="an extra arm of the layered learner with these LayeredQConfig overrides (e.g. "
                        "shield=false); repeat for more arms; the default arm always runs")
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

    if args.eval_every_steps is None:
        from experiments.crowd.spec import eval_periods

        share = 1.0 / max(1, len(eval_periods(args.train_periods, args.eval_every)) - 1)
        args.eval_every_steps = max(1, round(args.train_steps * share))
    known = registered_policies()
    labels = set()
    for entry in args.policy:
        name, _, path = entry.partition(":")
        if name not in known:
            parser.error(f"--policy: unknown policy {name!r}; registered: {', '.join(known)}")
        if path and name not in TRAINED:
            parser.error(f"--policy {entry}: NAME:PATH loads a saved policy of {', '.join(sorted(TRAINED))} only")
        label = method_name(name, cli.NO_STRATEGY, path)
        if path and label in labels:
            parser.error(f"--policy: two checkpoints are both called {label!r}: give folders of different names")
        labels.add(label)
    try:
        args.learner = [variants.canonical(variants.parse_overrides(t)) for t in args.learner]
    except ValueError as err:
        parser.error(f"--learner: {err}")
    if len(set(args.learner)) < len(args.learner) or "" in args.learner:
        parser.error("--learner: each arm must differ from the others and from the default")
    if args.address and args.backend != "ray":
        parser.error("--address needs --backend ray")
    try:
        _check_checkpoints(make_specs(args))
    except ValueError as err:  # e.g. more robots than the free space allows, a checkpoint for other robots
        parser.error(str(err))
    return args


def _check_checkpoints(specs: list[CrowdSpec]) -> None:
    """Load every ``NAME:PATH`` checkpoint once per robot count it meets, so that one saved for other robots
    stops the study before it starts (``ValueError`` naming it)."""
    from experiments.crowd.spec import make_env
    from swarmpqa.policy import make_policy

    seen = set()
    for s in specs:
        if s.checkpoint and (s.policy, s.checkpoint, s.n_agents) not in seen:
            seen.add((s.policy, s.checkpoint, s.n_agents))
            try:
                make_policy(s.policy, make_env(s), path=s.checkpoint)
            except ValueError as err:
                raise ValueError(f"--policy {s.policy}:{s.checkpoint} does not fit {s.n_agents} robots: {err}") from err


def identity(args: argparse.Namespace) -> dict[str, Any]:
    """The arguments that decide the results (everything but :data:`EXECUTION_FLAGS`)."""
    return {k: v for k, v in sorted(vars(args).items()) if k not in EXECUTION_FLAGS}


def make_specs(args: argparse.Namespace) -> list[CrowdSpec]:
    """Every run of the study; seed 0 of each setting records its final evaluation's first episode."""
    from swarmpqa.checkpoint import fingerprint
    from swarmpqa.config import config_from_kwargs

    arms = [{"training": t, "learner": arm,
             **({"phase_one_periods": args.phase_one_periods, "phase_two": args.phase_two}
                if t == variants.TWO_PHASE else {})}
            for arm in ["", *args.learner] for t in args.training]
    methods = [(p, s, arm if p == cli.LAYERED else {}) for p in args.policy if ":" not in p
               for s in (args.strategies if p == cli.LAYERED else [cli.NO_STRATEGY])
               for arm in (arms if p == cli.LAYERED else [{}])]
    for entry in (p for p in args.policy if ":" in p):
        name, _, path = entry.partition(":")
        folder = Path(path).expanduser().resolve()
        methods.append((name, cli.NO_STRATEGY, {"checkpoint": str(folder), "checkpoint_sha": fingerprint(folder)}))
    steps = {"train_steps": args.train_steps, "eval_every_steps": args.eval_every_steps,
             "train_worlds": args.train_worlds}
    specs = []
    for scen in args.scenario:
        for d in args.densities:
            for n in args.agents:
                config_from_kwargs(n_agents=n, obstacle_density=d, scenario=scen, max_steps=args.max_steps)
                for seed in range(args.seeds):
                    for pol, strat, extra in methods:
                        trained = pol in TRAINED and "checkpoint" not in extra
                        periods = 0 if pol in FIXED_POLICIES or pol in TRAINED else args.train_periods
                        specs.append(CrowdSpec(pol, strat, scen, float(d), int(n), seed, periods,
                                               args.eval_episodes, args.max_steps, args.eval_every,
                                               record=seed == 0, **(steps if trained else {}), **extra))
    return specs


def specs_from_config(config: Mapping[str, Any]) -> list[CrowdSpec]:
    """The run specs a run directory's ``config.json`` records, after checking that its recorded arguments
    still mean exactly these runs (``ValueError`` naming the first difference otherwise): what a rerun of
    the study from its ``config.json`` runs."""
    from experiments.provenance import recorded_specs

    return [CrowdSpec(**r) for r in recorded_specs(config, make_specs)]
