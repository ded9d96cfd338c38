"""The crowd study's command line: flags, budgets, and the list of run specs they mean.

**The default study** (no flag that names settings or methods): every method on the *congestion ladder*
-- random obstacle maps at 10 % and 20 % density, with N, 2N and 4N robots in the same 600 x 400 arena
(``--agents N``, default 8) -- and through a *bottleneck*, a doorway in a wall with 10 % clutter, with 2N
robots. Its arms (:data:`DEFAULT_ARMS`): the layered learner with PQA, RA and PQA's priors in every
behaviour (``pqa_all``); the learner as published with PQA and RA (``preset=paper``); APF; and the prior
alone (``prior``, the untrained learner). Each layered learner trains for ``--budget`` agent-steps and is
evaluated on the agent-step grid 128, 256, ..., budget (:func:`experiments.crowd.spec.eval_steps`); each
evaluation flies about :data:`EVAL_ROBOT_EPISODES` held-out robot-episodes (``ceil(16 / robots)`` tasks).

Naming settings (``--scenario``, ``--densities``, several ``--agents``) runs their cross product instead;
naming methods (``--policy``, ``--strategies``, ``--learner``, ``--training``) runs the cross product of
those; ``--train-periods N`` trains for N periods instead of a budget of agent-steps (the earlier schedule).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from experiments import cli, variants
from experiments.crowd.spec import LAYERED_POLICIES, SCENARIOS, CrowdSpec, method_name, trained_policies
from experiments.runner import BACKENDS
from swarmpqa.masks import MASKS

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
LADDER = 3  # the default study's robot counts: N, 2N, 4N
LADDER_DENSITIES = (0.1, 0.2)
BOTTLENECK = ("doorway", 0.1, 2)  # scenario, density, robots as a multiple of N
# (policy, strategy, learner overrides): the default study's arms
DEFAULT_ARMS = (("layered", "pqa", ""), ("layered", "ra", ""), ("layered", "pqa_all", ""),
                ("layered", "pqa", "preset=paper"), ("layered", "ra", "preset=paper"), ("apf", "-", ""),
                ("prior", "-", ""))
EVAL_ROBOT_EPISODES = 16  # robot-episodes per evaluation point: ceil(16 / robots) held-out tasks
# what a flag left out means when the study names its own settings or methods
CROSS = {"agents": [8], "scenario": ["random"], "densities": [0.1, 0.2], "strategies": ["pqa", "ra"],
         "policy": [cli.LAYERED]}
# --dynamic-avoidance swaps in DYNAMIC and its budget: robots crossing an obstacle-free ring, 1 to 32 of them
DYNAMIC = {"agents": [1, 2, 4, 8, 16, 32], "scenario": ["circle_swap"], "densities": [0.0],
           "strategies": ["pqa", "ra", "pqa_all"], "policy": [cli.LAYERED]}
DEFAULT = {"seeds": 32, "budget": 8_192, "train_periods": 0, "eval_episodes": 0, "max_steps": 400, "eval_every": 0,
           "train_steps": 30_000, "train_worlds": 4, "phase_one_periods": 40}
DYNAMIC_BUDGET = {"seeds": 5, "budget": 0, "train_periods": 60, "eval_episodes": 5, "max_steps": 300,
                  "eval_every": 20, "train_steps": 30_000, "train_worlds": 4, "phase_one_periods": 20}
QUICK = {"seeds": 1, "budget": 512, "train_periods": 0, "eval_episodes": 1, "max_steps": 60, "eval_every": 1,
         "train_steps": 400, "train_worlds": 2, "phase_one_periods": 1}
# flags that do not change any result: left out of the configuration's identity
EXECUTION_FLAGS = ("out", "workers", "backend", "address", "no_progress", "no_gif", "batch_size")


def parse_setting(text: str) -> tuple[str, float, int]:
    """``"doorway:0.1:16"`` -> ``("doorway", 0.1, 16)``: one setting of ``--settings`` (``ValueError`` naming
    the part that is wrong)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError("a setting is SCENARIO:DENSITY:ROBOTS, e.g. doorway:0.1:16")
    scenario, density, robots = parts
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario {scenario!r} is not one of {', '.join(SCENARIOS)}")
    d = float(density)
    if not 0.0 <= d <= 0.5:
        raise ValueError(f"density {density!r} must lie in [0, 0.5]")
    n = int(robots)
    if not 1 <= n <= 256:
        raise ValueError(f"robots {robots!r} must lie in [1, 256]")
    return scenario, d, n


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m experiments.crowd",
        description="The crowd study: every robot a layered-Q learner, every other robot a moving obstacle.",
        epilog=USAGE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    for add in (_setting_args, _budget_args, _learner_args, _run_args):
        add(p)
    return p


def _setting_args(parser: argparse.ArgumentParser) -> None:
    """Which settings and which methods: robots, scenarios, densities, policies and strategies."""
    p = parser.add_argument_group("settings and methods")
    strategies = ", ".join(cli.STRATEGY_CHOICES)
    p.add_argument("--agents", type=cli.list_of(int, "agent count", lo=1, hi=256), default=None,
                   help=(f"robots per world: one count N runs the default study's ladder (N, 2N, 4N robots on "
                        f"random maps at {', '.join(f'{100 * d:g} %' for d in LADDER_DENSITIES)}, 2N through a "
                        f"{BOTTLENECK[0]} at {100 * BOTTLENECK[1]:g} %; default N = {CROSS['agents'][0]}); several "
                        "counts run exactly those (a congestion sweep)").replace("%", "%%"))
    p.add_argument("--policy", type=cli.list_of(str, "policy"), default=None,
                   help="registered policies, comma-separated (default: the default study's arms, or layered "
                        "when --strategies, --learner or --training names methods); 'layered' expands over "
                        f"--strategies; {', '.join(sorted(trained_policies()))} train in each run for --train-steps; "
                        "NAME:PATH evaluates the policy saved in folder PATH instead (no training)")
    p.add_argument("--strategies", type=cli.strategy_list(), default=None,
                   help=f"strategies of the layered learner, from {strategies} (default: the default study's "
                        "arms, or pqa,ra when methods are named)")
    p.add_argument("--scenario", type=cli.list_of(str, "scenario", choices=SCENARIOS), default=None,
                   help=f"from {', '.join(SCENARIOS)}, comma-separated (default: the default study's settings, "
                        "or random when settings are named)")
    p.add_argument("--densities", type=cli.list_of(float, "density", lo=0.0, hi=0.5), default=None,
                   help="obstacle densities, comma-separated (default: the default study's, or 0.1,0.2 when "
                        "settings are named)")
    p.add_argument("--settings", dest="named_settings", type=cli.list_of(parse_setting, "setting"), default=None,
                   metavar="SCENARIO:DENSITY:ROBOTS[,...]",
                   help="exactly these settings, e.g. random:0.1:8,doorway:0.1:16 (instead of the default study's or "
                        "the cross product of --scenario, --densities and --agents)")
    p.add_argument("--dynamic-avoidance", action="store_true",
                   help=f"the dynamic-avoidance subtask: settings {DYNAMIC} and budget {DYNAMIC_BUDGET} unless given")


def _budget_args(parser: argparse.ArgumentParser) -> None:
    """How much: seeds, training budget, evaluation schedule, trainers and their device."""
    p = parser.add_argument_group("seeds and budget")
    p.add_argument("--seeds", type=cli.bounded_int(1, 1000), default=None,
                   help=f"seeds (maps and learners) per setting (default {DEFAULT['seeds']})")
    p.add_argument("--first-seed", type=cli.bounded_int(0, 10**9), default=0,
                   help="the seeds are FIRST, FIRST+1, ... (default 0; a larger one gives maps and tasks that no "
                        "study with the default has met: held-out seeds)")
    p.add_argument("--budget", type=cli.bounded_int(1, 10**9), default=None,
                   help="agent-steps (steps of live robots) each layered learner trains for, evaluated after "
                        f"128, 256, ... agent-steps and at the budget (default {DEFAULT['budget']})")
    p.add_argument("--train-periods", type=cli.bounded_int(0, 1_000_000), default=None,
                   help="train for this many periods instead of a budget of agent-steps, evaluated by "
                        "--eval-every (the earlier schedule)")
    p.add_argument("--eval-episodes", type=cli.bounded_int(1, 100_000), default=None,
                   help="held-out greedy evaluation tasks per run, flown at every evaluation (default: "
                        f"ceil({EVAL_ROBOT_EPISODES} / robots), about {EVAL_ROBOT_EPISODES} robot-episodes)")
    p.add_argument("--eval-every", type=cli.bounded_int(0, 1_000_000), default=None,
                   help="with --train-periods: evaluate every K training periods, and at 0 and at the end; 0: "
                        "after 1, 2, 4, 8, ... periods (doubling, the default)")
    p.add_argument("--max-steps", type=cli.bounded_int(1, 1_000_000), default=None,
                   help=f"step limit of one episode (default {DEFAULT['max_steps']})")
    p.add_argument("--train-steps", type=cli.bounded_int(1, 10**9), default=None,
                   help="agent-steps (steps of live robots) each run of a policy with a trainer "
                        f"({', '.join(sorted(trained_policies()))}) trains for "
                        f"(default {DEFAULT['train_steps']})")
    p.add_argument("--eval-every-steps", type=cli.bounded_int(1, 10**9), default=None,
                   help="evaluate those policies every N agent-steps, and at 0 and the end (default: as many "
                        "evaluations as the layered learner gets, train-steps x eval-every / train-periods)")
    p.add_argument("--train-worlds", type=cli.bounded_int(1, 4096), default=None,
                   help="worlds of the batched env they train on, all on the run's map, one task per world "
                        f"episode from the run's training tasks (default {DEFAULT['train_worlds']})")
    p.add_argument("--trainer", action="append", default=[], metavar="POLICY:KEY=VALUE[,KEY=VALUE]",
                   help="hyper-parameters of a policy's trainer over its defaults, e.g. "
                        "sb3_ppo:batch_size=1024,lr=0.001 (tuples as a|b, e.g. hidden=128|128); once per policy")
    p.add_argument("--device", default=None,
                   help="torch device the policies with a trainer train on: cpu (default), cuda, cuda:1 or auto (the "
                        "GPU when one is present); evaluation flies on the CPU")


def _learner_args(parser: argparse.ArgumentParser) -> None:
    """How the layered learner trains: schedule, its arms (--learner) and masks for the other policies."""
    p = parser.add_argument_group("learner arms")
    p.add_argument("--training", type=cli.list_of(str, "training schedule", choices=variants.SCHEDULES),
                   default=None,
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
                        "shield=false, or preset=paper for the learner as published); repeat for more arms; the "
                        "default arm always runs. Keys by section: " + variants.fields_by_section().replace("%", "%%"))
    p.add_argument("--mask", type=cli.list_of(str, "mask", choices=MASKS), default=None,
                   help="also fly every policy but the layered learner behind this action mask, as arms named "
                        "POLICY+shield beside the bare ones (shield: the layered learner's one-step safety filter, "
                        "swarmpqa.masks; a trained policy trains bare and is evaluated behind it); the layered "
                        "learner has its own (--learner shield=false flies it bare)")


def _run_args(parser: argparse.ArgumentParser) -> None:
    """Where and how the run executes: output, workers, batching, backend, progress."""
    p = parser.add_argument_group("execution")
    p.add_argument("--quick", action="store_true", help=f"tiny budget for smoke tests: {QUICK}")
    p.add_argument("--out", default=None,
                   help="run directory to write or resume (default: a new runs/crowd-<hash>-<time>)")
    p.add_argument("--workers", type=cli.bounded_int(1, 512), default=cli.default_workers(),
                   help="local worker processes, or local Ray CPUs (default: the CPUs available)")
    p.add_argument("--batch-size", type=cli.bounded_int(0, 4096), default=64,
                   help="runs flown together as one unit of work, settings of one robot count and step limit "
                        "mixed (default 64; 0: every run alone through the PettingZoo dicts, the reference "
                        "path; the results are the same)")
    p.add_argument("--backend", choices=BACKENDS, default="process", help="process pool (default) or ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--no-gif", action="store_true", help="skip the GIF of an evaluation episode")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.named_settings is not None and (args.scenario is not None or args.densities is not None
                                            or args.agents is not None or args.dynamic_avoidance):
        parser.error("--settings names every setting: leave out --scenario, --densities, --agents and "
                     "--dynamic-avoidance")
    args.default_settings = (args.named_settings is None and not args.dynamic_avoidance and args.scenario is None
                             and args.densities is None and (args.agents is None or len(args.agents) == 1))
    args.default_arms = (not args.dynamic_avoidance and args.policy is None and args.strategies is None
                         and not args.learner and args.training is None)
    budget = QUICK if args.quick else DYNAMIC_BUDGET if args.dynamic_avoidance else DEFAULT
    if args.train_periods is not None and args.budget is None:
        args.budget = 0  # the period schedule
    cli.fill_budget(args, DYNAMIC if args.dynamic_avoidance else CROSS)
    cli.fill_budget(args, budget)
    if args.training is None:
        args.training = [variants.ONLINE]
    if args.budget and args.train_periods:
        parser.error("--budget and --train-periods are two schedules: give one of them")
    if args.eval_every_steps is None:
        from experiments.crowd.spec import eval_periods, eval_steps

        points = eval_steps(args.budget) if args.budget else eval_periods(args.train_periods, args.eval_every)
        args.eval_every_steps = max(1, round(args.train_steps / max(1, len(points) - 1)))
    _check_policies(parser, args)
    args.learner = _learner_arms(parser, args)
    if args.mask and not any(p not in LAYERED_POLICIES for p, _, _ in arms(args)):
        parser.error("--mask: no arm to mask (it applies to policies other than the layered learner, which has "
                     "its own shield: --learner shield=false flies it bare)")
    args.trainer = _trainer_options(parser, args)
    if args.device:
        _check_device(parser, args)
    if args.address and args.backend != "ray":
        parser.error("--address needs --backend ray")
    args.settings = [list(s) for s in settings(args)]
    try:
        _check_checkpoints(make_specs(args))
    except ValueError as err:  # e.g. more robots than the free space allows, a checkpoint for other robots
        parser.error(str(err))
    return args


def _check_policies(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``--policy``: registered names, ``NAME:PATH`` only for trained policies, checkpoints named apart."""
    from swarmpqa.policy import registered_policies

    known = registered_policies()
    labels = set()
    for entry in args.policy:
        name, _, path = entry.partition(":")
        if name not in known:
            parser.error(f"--policy: unknown policy {name!r}; registered: {', '.join(known)}")
        if path and name not in trained_policies():
            parser.error(f"--policy {entry}: NAME:PATH loads a saved policy of "
                         f"{', '.join(sorted(trained_policies()))} only")
        label = method_name(name, cli.NO_STRATEGY, path)
        if path and label in labels:
            parser.error(f"--policy: two checkpoints are both called {label!r}: give folders of different names")
        labels.add(label)


def _learner_arms(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[str]:
    """``--learner``: each arm's overrides in canonical text, each differing from the default and the others."""
    try:
        parsed = [variants.parse_overrides(t) for t in args.learner]
    except ValueError as err:
        parser.error(f"--learner: {err}")
    for text, overrides in zip(args.learner, parsed):
        if variants.same_as_default(overrides):
            parser.error(f"--learner {text}: this arm is the default learner itself (it runs anyway)")
    arms_ = [variants.canonical(o) for o in parsed]
    if len(set(arms_)) < len(arms_) or "" in arms_:
        parser.error("--learner: each arm must differ from the others and from the default")
    return arms_


def _check_device(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``--device``: one this torch build and machine have, and a policy of the study that trains on it."""
    try:
        from policies.qnet import pick_device
    except ImportError as err:
        parser.error(f"--device needs torch ({err})")
    try:
        pick_device(args.device, "--device")
    except ValueError as err:
        parser.error(str(err))
    if not any(p in trained_policies() for p, _, extra in arms(args) if "checkpoint" not in extra):
        parser.error("--device: no policy of the study trains in the run "
                     f"({', '.join(sorted(trained_policies()))} do)")


def _trainer_options(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, str]:
    """``--trainer`` as ``{policy: canonical KEY=VALUE text}``, each checked by the trainer's config (an
    unknown option or a bad value is a usage error naming it)."""
    if isinstance(args.trainer, Mapping):  # already parsed (a recorded configuration)
        return dict(args.trainer)
    from experiments.policy_configs import trainer_config

    out: dict[str, str] = {}
    for text in args.trainer:
        name, sep, items = text.partition(":")
        if not sep or name not in trained_policies():
            parser.error(f"--trainer {text}: give POLICY:KEY=VALUE[,...] for a policy with a trainer "
                         f"({', '.join(sorted(trained_policies()))})")
        if name in out:
            parser.error(f"--trainer: {name} is given twice (put all its options in one --trainer)")
        options = {}
        for item in items.split(","):
            key, eq, value = item.partition("=")
            if not eq or not key.strip() or key.strip() in options or key.strip() == "device":
                parser.error(f"--trainer {text}: {item!r} is not a new KEY=VALUE (the device is --device)")
            options[key.strip()] = variants.literal(value)
        if name not in {p.partition(":")[0] for p in args.policy}:
            parser.error(f"--trainer {text}: {name} is not among --policy")
        try:
            trainer_config(name, args.train_steps, args.train_worlds, 1, **options)
        except (ValueError, TypeError) as err:
            parser.error(f"--trainer {text}: {err}")
        except ImportError as err:
            parser.error(f"--trainer {text}: {err}")
        out[name] = variants.canonical(options)
    return out


def settings(args: argparse.Namespace) -> list[tuple[str, float, int]]:
    """The study's settings ``(scenario, density, robots)``: the default study's ladder and bottleneck (see
    the module docstring), those of ``--settings``, or the cross product of the named scenarios, densities
    and robot counts."""
    if getattr(args, "named_settings", None):
        return [(scen, float(d), int(n)) for scen, d, n in args.named_settings]
    if getattr(args, "default_settings", False):
        n = args.agents[0]
        ladder = [("random", float(d), n * 2**k) for d in LADDER_DENSITIES for k in range(LADDER)]
        scen, d, times = BOTTLENECK
        return [*ladder, (scen, float(d), n * times)]
    return [(scen, float(d), int(n)) for scen in args.scenario for d in args.densities for n in args.agents]


def arms(args: argparse.Namespace) -> list[tuple[str, str, dict[str, Any]]]:
    """The study's methods ``(policy, strategy, variant fields)``: the default arms, or the cross product of
    ``--policy`` (``layered`` over ``--strategies``, ``--learner`` arms and ``--training`` schedules); then,
    for each ``--mask``, every arm of a policy other than the layered learner again, behind that mask."""
    def variant(training: str, learner: str) -> dict[str, Any]:
        return {"training": training, "learner": learner,
                **({"phase_one_periods": args.phase_one_periods, "phase_two": args.phase_two}
                   if training == variants.TWO_PHASE else {})}

    methods = _unmasked_arms(args, variant)
    masked = [(p, s, {**extra, "mask": m}) for m in (getattr(args, "mask", None) or [])
              for p, s, extra in methods if p not in LAYERED_POLICIES]
    return methods + masked


def _unmasked_arms(args: argparse.Namespace, variant: Any) -> list[tuple[str, str, dict[str, Any]]]:
    if getattr(args, "default_arms", False):
        return [(p, s, variant(variants.ONLINE, learner) if p == cli.LAYERED else {}) for p, s, learner in
                DEFAULT_ARMS]
    variants_ = [variant(t, arm) for arm in ["", *args.learner] for t in args.training]
    methods = [(p, s, v if p == cli.LAYERED else {}) for p in args.policy if ":" not in p
               for s in (args.strategies if p == cli.LAYERED else [cli.NO_STRATEGY])
               for v in (variants_ if p == cli.LAYERED else [{}])]
    from swarmpqa.checkpoint import fingerprint

    for entry in (p for p in args.policy if ":" in p):
        name, _, path = entry.partition(":")
        folder = Path(path).expanduser().resolve()
        methods.append((name, cli.NO_STRATEGY, {"checkpoint": str(folder), "checkpoint_sha": fingerprint(folder)}))
    return methods


def eval_episodes(args: argparse.Namespace, n_agents: int) -> int:
    """Held-out tasks per evaluation: ``--eval-episodes``, or about :data:`EVAL_ROBOT_EPISODES` robot-episodes."""
    return args.eval_episodes or max(1, math.ceil(EVAL_ROBOT_EPISODES / n_agents))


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
    """Every run of the study; the first seed of each setting records its final evaluation's first episode."""
    from swarmpqa.config import config_from_kwargs

    methods = arms(args)
    trainable = trained_policies()
    steps = {"train_steps": args.train_steps, "eval_every_steps": args.eval_every_steps,
             "train_worlds": args.train_worlds, "device": getattr(args, "device", None) or ""}
    tuned = getattr(args, "trainer", None) or {}
    specs = []
    for scen, d, n in (tuple(s) for s in args.settings):
        config_from_kwargs(n_agents=n, obstacle_density=d, scenario=scen, max_steps=args.max_steps)
        episodes = eval_episodes(args, n)
        first = getattr(args, "first_seed", 0)
        for seed in range(first, first + args.seeds):
            for pol, strat, extra in methods:
                trained = pol in trainable and "checkpoint" not in extra
                learns = pol == cli.LAYERED
                periods = args.train_periods if learns else 0
                budget = args.budget if learns else 0
                specs.append(CrowdSpec(pol, strat, scen, float(d), int(n), seed, periods, episodes, args.max_steps,
                                       args.eval_every, record=seed == first, budget=budget,
                                       **(steps if trained else {}),
                                       **({"trainer_options": tuned.get(pol, "")} if trained else {}), **extra))
    return specs


def specs_from_config(config: Mapping[str, Any]) -> list[CrowdSpec]:
    """The run specs a run directory's ``config.json`` records, after checking that its recorded arguments
    still mean exactly these runs (``ValueError`` naming the first difference otherwise): what a rerun of
    the study from its ``config.json`` runs."""
    from experiments.provenance import recorded_specs

    return [CrowdSpec(**r) for r in recorded_specs(config, make_specs)]
