"""``python -m experiments.leaderboard``: every registered policy ranked on one fixed suite.

The suite (:data:`SUITE`) is four settings of the crowd study: random maps at 10 % and 20 % obstacles with
8 robots, a doorway (a bottleneck) at 10 % with 16 robots, and a dense crowd of 32 robots at 10 %. Its
seeds start at :data:`FIRST_SEED`, so their maps and tasks are held out from every study run with the
default seeds (the crowd study's, and any tuning done with them). Budgets are fixed per policy class:
the layered learner (PQA and RA) trains for the crowd study's ``--budget`` agent-steps, a policy with a
trainer (:func:`policies.training.trainable`: DQN, MAPPO, SB3 PPO) for ``--train-steps``, and every
other policy (APF, ORCA, the prior, random, a policy registered by a user's package) flies as it is.

The runs are the crowd study's (:mod:`experiments.crowd`, the same code, run directory and report); the
leaderboard adds ``leaderboard.md`` and ``leaderboard.html`` to it: a ranking by *suite completion* (the
mean over the suite's settings of the greedy completion rate, with a t-interval over seeds: seed ``k``'s
value is its mean over the settings) and a table per setting of completion, collision rate, steps with
the step limit charged to every robot that did not arrive, and the cost of training (agent-steps and
seconds), each with its 95 % t-interval over seeds. Privileged baselines are marked. Policies whose
optional dependency is missing are listed as not run, with the reason.

A policy joins the table by being registered: ``swarmpqa.policy.register_policy`` in code that the worker
processes import too, or, from any installed package, an entry point in the ``swarmpqa.policies`` group
(``name = "package.module:factory"``), which every process finds.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments import cli, report_html, stats
from experiments.crowd.metrics import PRIVILEGED, bounds, panel_name, setting_of, shown
from experiments.files import atomic_write_text
from experiments.runner import BACKENDS
from experiments.tables import caption, fmt_ci, markdown_table
from swarmpqa.masks import MASKS

EXPERIMENT = "leaderboard"
SUITE = (("random", 0.1, 8), ("random", 0.2, 8), ("doorway", 0.1, 16), ("random", 0.1, 32))
FIRST_SEED = 10_000
SEEDS = 5
# registered names that are the same learner as an arm of the table (layered:pqa, layered:ra)
ALIASES = frozenset({"layered_pqa", "layered_ra"})
METRICS = (("completion", "completion"), ("collision_rate", "collision rate"),
           ("steps_charged", "steps (limit charged)"))
# flags handed to the crowd study as they are
PASSED = ("budget", "train_steps", "train_worlds", "max_steps", "mask", "device", "out", "workers", "backend",
          "address")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.leaderboard", description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="settings: " + ", ".join(panel_name(s) for s in SUITE))
    p.add_argument("--policy", type=cli.list_of(str, "policy"), default=None,
                   help="the policies to rank (default: every registered one whose dependencies are installed; "
                        "'layered' is ranked with PQA and with RA)")
    p.add_argument("--seeds", type=cli.bounded_int(1, 1000), default=SEEDS,
                   help=f"held-out seeds per setting, from {FIRST_SEED} on (default {SEEDS})")
    p.add_argument("--budget", type=cli.bounded_int(1, 10**9), default=None,
                   help="agent-steps the layered learner trains for (default: the crowd study's)")
    p.add_argument("--train-steps", type=cli.bounded_int(1, 10**9), default=None,
                   help="agent-steps each policy with a trainer trains for (default: the crowd study's)")
    p.add_argument("--train-worlds", type=cli.bounded_int(1, 4096), default=None,
                   help="worlds of the batched env those train on (default: the crowd study's)")
    p.add_argument("--device", default=None,
                   help="torch device the policies with a trainer train on (cpu, cuda, auto; default cpu)")
    p.add_argument("--trainer", action="append", default=[], metavar="POLICY:KEY=VALUE[,KEY=VALUE]",
                   help="hyper-parameters of a policy's trainer over its defaults (as the crowd study's --trainer)")
    p.add_argument("--max-steps", type=cli.bounded_int(1, 1_000_000), default=None,
                   help="step limit of an episode (default: the crowd study's)")
    p.add_argument("--mask", choices=MASKS, default=None,
                   help="also rank every policy but the layered learner behind this action mask (swarmpqa.masks)")
    p.add_argument("--quick", action="store_true", help="the crowd study's smoke budget (numbers mean nothing)")
    p.add_argument("--out", default=None, help="run directory to write or resume")
    p.add_argument("--workers", type=cli.bounded_int(1, 512), default=cli.default_workers(),
                   help="local worker processes (default: the CPUs available)")
    p.add_argument("--backend", choices=BACKENDS, default=None, help="process pool (default) or ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--no-gif", action="store_true", help="skip the GIF of an evaluation episode")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def available_policies() -> tuple[list[str], dict[str, str]]:
    """Every registered policy but the aliases, split into those that load and ``{name: reason}`` for those
    whose optional dependency is missing."""
    from swarmpqa.policy import _resolve, registered_policies

    ok, missing = [], {}
    for name in registered_policies():
        if name in ALIASES:
            continue
        try:
            _resolve(name)
        except ImportError as err:
            missing[name] = str(err).split(". Install")[0]
            continue
        ok.append(name)
    return ok, missing


def crowd_argv(args: argparse.Namespace, policies: Sequence[str]) -> list[str]:
    """The crowd study's command line for this leaderboard."""
    argv = ["--settings", ",".join(f"{s}:{d:g}:{n}" for s, d, n in SUITE), "--first-seed", str(FIRST_SEED),
            "--seeds", str(args.seeds), "--policy", ",".join(policies)]
    if cli.LAYERED in policies:
        argv += ["--strategies", "pqa,ra"]
    for name in PASSED:
        value = getattr(args, name)
        if value is not None:
            argv += [f"--{name.replace('_', '-')}", str(value)]
    for text in args.trainer:
        argv += ["--trainer", text]
    return argv + [f"--{f.replace('_', '-')}" for f in ("quick", "no_gif", "no_progress") if getattr(args, f)]


def policy_class(method: str, crowd_args: argparse.Namespace) -> tuple[str, str]:
    """``(class, budget)`` of a method: the layered learner, a policy trained in the run, or one that flies
    as it is (privileged where it reads more than the observation)."""
    from experiments.crowd.metrics import trains_on_steps

    base = method.split("+")[0]
    if base.split(":")[0] == cli.LAYERED:
        return "tabular learner", f"{crowd_args.budget:,} agent-steps"
    if trains_on_steps(method):
        return "deep, trained in the run", f"{crowd_args.train_steps:,} agent-steps"
    if base.split(":")[0] in PRIVILEGED:
        return "fixed, privileged", "none"
    return "fixed", "none"


def ranking(per_seed: Sequence[Mapping[str, Any]], settings: Sequence[tuple]) -> list[dict[str, Any]]:
    """One row per method, best first: suite completion (the mean over ``settings`` of each seed's
    completion, then its t-interval over seeds; a seed missing a setting counts as missing) and the mean
    collision rate likewise; ties broken by fewer collisions, then by name."""
    by: dict[str, dict[float, dict[tuple, Mapping]]] = {}
    for r in per_seed:
        by.setdefault(r["method"], {}).setdefault(r["seed"], {})[setting_of(r)] = r
    out = []
    for method, seeds in by.items():
        row: dict[str, Any] = {"method": method}
        for metric, _ in METRICS[:2]:
            values = [sum(s[k][metric] for k in settings) / len(settings) if all(k in s for k in settings)
                      else float("nan") for s in seeds.values()]
            m, lo, hi, n = stats.t_interval(values, bounds=bounds(metric))
            row.update({metric: m, f"{metric}_lo": lo, f"{metric}_hi": hi, "seeds": n})
        row["per_setting"] = {k: stats.t_interval([s[k]["completion"] for s in seeds.values() if k in s],
                                                  bounds=(0.0, 1.0)) for k in settings}
        out.append(row)
    return sorted(out, key=lambda r: (-_num(r["completion"]), _num(r["collision_rate"]), r["method"]))


def _num(x: float) -> float:
    return x if x == x else float("-inf")  # NaN sorts last by completion


def cost_by_method(per_seed: Sequence[Mapping[str, Any]]) -> dict[tuple, tuple]:
    """``(method, setting)`` -> t-intervals of the training agent-steps and seconds over seeds."""
    groups: dict[tuple, list[Mapping]] = {}
    for r in per_seed:
        groups.setdefault((r["method"], *setting_of(r)), []).append(r)
    return {k: tuple(stats.t_interval([r[c] for r in rows], bounds=(0.0, float("inf")))
                     for c in ("agent_steps", "train_seconds"))
            for k, rows in groups.items()}


def leaderboard_markdown(results: Sequence[Mapping[str, Any]], per_seed: Sequence[Mapping[str, Any]],
                         crowd_args: argparse.Namespace, missing: Mapping[str, str]) -> str:
    """The leaderboard page: the ranking, then every setting's table."""
    settings = [(s, float(d), int(n)) for s, d, n in crowd_args.settings]
    ranked = ranking(per_seed, settings)
    lines = ["# Leaderboard: every registered policy on the crowd suite", ""]
    if crowd_args.quick or crowd_args.seeds < stats.MIN_UNITS:
        lines += [f"**{'SMOKE RUN (--quick): a tiny budget; these numbers mean nothing.' if crowd_args.quick else ''}"
                  f"{' ' if crowd_args.quick else ''}{crowd_args.seeds} seed(s) per setting: intervals are wide "
                  "or missing.**", ""]
    first = crowd_args.first_seed
    lines += [f"Settings: {'; '.join(panel_name(s) for s in settings)}. Seeds {first} to "
              f"{first + crowd_args.seeds - 1} per setting (held out from studies run with the default seeds, "
              f"0 on); every policy meets the same maps and held-out tasks (at most {crowd_args.max_steps} steps "
              f"an episode). Budgets: the layered learner {crowd_args.budget:,} agent-steps of training, each "
              f"policy with a trainer {crowd_args.train_steps:,} agent-steps on {crowd_args.train_worlds} "
              "worlds, the others none.", ""]
    lines += ["## Ranking", "", *caption("Suite completion: each seed's greedy completion averaged over the "
                                         "settings, then the mean over seeds with its 95 % t-interval; "
                                         "collisions likewise (share of robot-episodes ending in a collision)."),
              ""]
    head = ["rank", "policy", "class", "training budget", "suite completion", "collision rate",
            *(f"completion: {panel_name(s)}" for s in settings)]
    rows = []
    for i, r in enumerate(ranked, 1):
        cls, budget = policy_class(r["method"], crowd_args)
        rows.append([i, shown(r["method"]), cls, budget,
                     *(fmt_ci(r[m], r[f"{m}_lo"], r[f"{m}_hi"]) for m in ("completion", "collision_rate")),
                     *(fmt_ci(*r["per_setting"][s][:3]) for s in settings)])
    lines += [markdown_table(head, rows), ""]
    order = {r["method"]: i for i, r in enumerate(ranked)}
    cost = cost_by_method(per_seed)
    for s in settings:
        lines += [f"## {panel_name(s)}", ""]
        head = ["policy", *(label for _, label in METRICS), "training agent-steps", "training seconds"]
        here = sorted((r for r in results if setting_of(r) == s),
                      key=lambda r: order.get(r["method"], len(order)))
        rows = []
        for r in here:
            steps, secs = cost[(r["method"], *s)]
            rows.append([shown(r["method"]), *(fmt_ci(r[m], r[f"{m}_lo"], r[f"{m}_hi"]) for m, _ in METRICS),
                         f"{steps[0]:,.0f}", fmt_ci(*secs[:3])])
        lines += [markdown_table(head, rows), ""]
    if missing:
        lines += ["Not run (an optional dependency is missing): "
                  + "; ".join(f"{k} ({v})" for k, v in sorted(missing.items())) + ".", ""]
    lines += ["The runs' full report (every endpoint, test and figure) is `report.html` beside this page.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from experiments.crowd import args as crowd
    from experiments.crowd.report import build_report
    from experiments.crowd.study import STUDY
    from experiments.driver import drive

    cli.limit_threads()
    args = build_parser().parse_args(argv)
    ok, missing = available_policies()
    if args.policy is not None:
        asked = [p.partition(":")[0] for p in args.policy]
        for name in asked:
            if name in missing:
                build_parser().error(f"--policy: {name} cannot run here: {missing[name]}")
        policies, missing = list(args.policy), {}
    else:
        policies = ok
    crowd_args = crowd.parse_args(crowd_argv(args, policies))

    def report(out: Path, records: list, _args: Any, reused: Any = ()) -> dict[str, Any]:
        summary = build_report(out, records, crowd_args, reused)
        text = leaderboard_markdown(summary["results"], summary["seeds"], crowd_args, missing)
        atomic_write_text(out / "leaderboard.md", text)
        report_html.write_report(out / "leaderboard.html", "Leaderboard", text, [])
        print(f"leaderboard: {out / 'leaderboard.md'} (and leaderboard.html)")
        return summary

    return drive(dataclasses.replace(STUDY, name=EXPERIMENT, build_report=report), crowd_args)


if __name__ == "__main__":
    sys.exit(main())
