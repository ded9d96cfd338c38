"""Everything ``python -m experiments.paper`` writes after its runs, in a fixed order: the raw tables
(``periods.csv``: every training period; ``eval.csv``: every held-out greedy period), the statistics
tables (``eval_curve_per_seed.csv``, ``eval_curve.csv``, ``learning_speed.csv``, ``per_seed.csv``,
``per_task.csv``, ``results.csv``, ``tests.csv``), the figures, then ``summary.md`` and ``report.html`` (the
summary with every figure embedded, one file); and ``config.json`` before the runs."""

from __future__ import annotations

from argparse import Namespace
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments import cli, provenance, report_html
from experiments.files import atomic_write_csv, atomic_write_text
from experiments.paper import figures, tables
from experiments.paper.metrics import SPEC_COLUMNS, arm_of
from experiments.paper.spec import PaperSpec, make_env, task_seeds
from experiments.paper.summary import summary_markdown
from experiments.policy_configs import policy_config
from experiments.runner import collect_tables, spec_dict


def write_run_config(out: Path, args: Namespace, specs: Sequence[PaperSpec]) -> Path:
    """``config.json``: arguments, the env config of each density, the full resolved config of every
    strategy's learner, every run's spec and seeds."""
    envs, policies = {}, {}
    for spec in specs:
        if str(spec.density) not in envs:
            envs[str(spec.density)] = make_env(spec).config.to_dict()
        if spec.strategy not in policies:
            name, options = cli.policy_options(spec.policy, spec.strategy)
            policies[spec.strategy] = policy_config(name, make_env(spec), **options)
    runs = [{"spec": spec_dict(s), "seeds": {k: v for k, v in task_seeds(s).items() if k != "periods"}}
            for s in specs]
    return provenance.write_config(out, "paper", vars(args), env_config=envs, policies=policies, runs=runs)


def build_report(out: Path, records: list[Mapping], args: Namespace,
                 reused_keys: Collection[str] = ()) -> dict[str, Any]:
    """Write every table, figure, ``summary.md`` and ``report.html``; return what the terminal table needs."""
    raw = collect_tables(records, SPEC_COLUMNS)
    for rows in raw.values():
        for r in rows:
            r["strategy"] = arm_of(r)
    periods, evals = raw.get("periods", []), raw.get("eval", [])
    for r in periods:  # the curriculum's hold phase: every strategy flies the same, full distance
        r["at_final"] = r["start_distance"] >= args.final_distance - 1e-6
    atomic_write_csv(out / "periods.csv", periods)
    atomic_write_csv(out / "eval.csv", evals)
    curve_seeds = tables.eval_curve_seed_table(evals)
    curve = tables.eval_curve_table(curve_seeds)
    speed, speed_seeds = tables.speed_tables(curve_seeds, censor=args.periods + args.eval_every)
    seed_units = tables.unit_table(periods, evals, ["seed"], speed_seeds)
    task_units = tables.unit_table(periods, evals, ["seed", "start_point"])
    results = tables.results_table(seed_units)
    strategies = list(dict.fromkeys(r["strategy"] for r in results))
    densities = sorted({r["density"] for r in results})
    tests = tables.adjust(tables.tests_table(seed_units, task_units, strategies, densities, periods), args.quick)
    for name, rows in (("eval_curve_per_seed", curve_seeds), ("eval_curve", curve), ("learning_speed", speed),
                       ("per_seed", seed_units), ("per_task", task_units), ("results", results), ("tests", tests)):
        atomic_write_csv(out / f"{name}.csv", rows)
    figs = {**figures.bar_figures(out, results),
            "learning": figures.learning_figure(out, curve, periods, speed, args.periods, args.eval_every,
                                                args.eval_episodes)}
    fig7, fig7_how = figures.trajectory_figure(out, records)
    if fig7:
        figs["fig7"] = fig7
    note = provenance.reuse_note(records, reused_keys)
    text = summary_markdown(results, tests, speed, strategies, densities, args, fig7_how, note)
    atomic_write_text(out / "summary.md", text)
    report_html.write_report(out / "report.html", text.splitlines()[0].lstrip("# "), text, figures.captions(figs))
    return {"results": results, "tests": tests, "speed": speed, "figures": figs}
