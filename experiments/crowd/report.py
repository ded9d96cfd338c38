"""Everything ``python -m experiments.crowd`` writes after its runs, in a fixed order: the raw tables
(``robots.csv``: every robot of every episode, train and eval; ``teams.csv``: every episode;
``progress.csv``: the training periods, agent-steps and seconds before every evaluation), then the
statistics tables (``eval_curve_per_seed.csv`` and ``eval_curve.csv``: the greedy evaluation curve;
``learning_speed.csv``; ``per_seed.csv``; ``results.csv``; ``train_curves.csv``; ``tests.csv``), then the
figures, then ``summary.md`` and ``report.html`` (the summary with every figure embedded, one file); and
``config.json`` before the runs start."""

from __future__ import annotations

import math
from argparse import Namespace
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments import cli, provenance, report_html, stats
from experiments.crowd import endpoints, figures, headline, learner, tables
from experiments.crowd.metrics import SPEC_COLUMNS, method_of, shown
from experiments.crowd.spec import CrowdSpec, make_env, run_seeds, trainer_options
from experiments.crowd.summary import checkpoint_notes, comparison_sentence, study_markdown, summary_markdown
from experiments.files import atomic_write_csv, atomic_write_text
from experiments.policy_configs import policy_config, trainer_config
from experiments.runner import collect_tables, spec_dict
from experiments.tables import fmt_metric, markdown_table


def policy_configs(specs: Sequence[CrowdSpec]) -> list[dict[str, Any]]:
    """The full resolved config of every method, once per robot count it runs at (a trainer's schedule
    may depend on it): the policy's config dataclass, or the trainer's hyper-parameters."""
    out, seen = [], set()
    for s in specs:
        if (s.method, s.n_agents) in seen:
            continue
        seen.add((s.method, s.n_agents))
        if s.trains_on_steps:
            entry = trainer_config(s.policy, s.train_steps, s.train_worlds, s.n_agents, **trainer_options(s))
        else:
            name, options = cli.policy_options(s.policy, s.strategy)
            if s.checkpoint:
                options["path"] = s.checkpoint
            entry = policy_config(name, make_env(s), **options)
        out.append({"method": s.method, "n_agents": s.n_agents, **entry})
    return out


def write_run_config(out: Path, args: Namespace, specs: Sequence[CrowdSpec]) -> Path:
    """``config.json``: arguments, the env config of every setting, the full resolved config of every
    policy, every run's spec and seeds."""
    envs = {}
    for s in specs:
        key = f"{s.scenario}/d{s.density:g}/n{s.n_agents}"
        if key not in envs:
            envs[key] = make_env(s).config.to_dict()
    runs = [{"spec": spec_dict(s), "seeds": {k: v for k, v in run_seeds(s).items() if k in ("map", "learner")}}
            for s in specs]
    return provenance.write_config(out, "crowd", vars(args), env_config=envs, policies=policy_configs(specs),
                                   runs=runs)


def build_report(out: Path, records: list[Mapping], args: Namespace,
                 reused_keys: Collection[str] = ()) -> dict[str, Any]:
    """Write every table, figure, ``summary.md`` and ``report.html``; return what the terminal table needs."""
    t = _write_tables(out, records, args)
    figs, replay_note = _write_figures(out, records, args, t)
    note = provenance.reuse_note(records, reused_keys)
    neighbor_range = make_env(CrowdSpec(**records[0]["spec"])).config.sensors.neighbor_range if records else math.nan
    results, tests = t["results"], t["tests"]
    methods = list(dict.fromkeys(r["method"] for r in results))
    settings = list(dict.fromkeys(tuple(r[k] for k in ("scenario", "density", "n_agents")) for r in results))
    learner_lines = [*learner.phase_one_section(t["phase_one"]), *learner.diagnostics_section(t["diagnostics"])]
    if t["budget_mode"]:
        text = study_markdown(results, tests, t["endpoints"], heldout_counts(records), args, replay_note, figs,
                              note, neighbor_range, learner_lines, notes=checkpoint_notes(records))
    else:
        learner_lines = [*learner.variants_section(tests, methods, settings, comparison_sentence), *learner_lines]
        text = summary_markdown(results, tests, t["learning_speed"], heldout_counts(records), args, replay_note,
                                figs, note, neighbor_range, curve=t["eval_curve"], learner_lines=learner_lines,
                                notes=checkpoint_notes(records))
    atomic_write_text(out / "summary.md", text)
    report_html.write_report(out / "report.html", text.splitlines()[0].lstrip("# "), text, figures.captions(figs))
    return {"results": results, "seeds": t["per_seed"], "tests": tests, "speed": t["learning_speed"],
            "figures": figs, "quick": bool(args.quick), "report": out / "report.html"}


def _write_tables(out: Path, records: list[Mapping], args: Namespace) -> dict[str, Any]:
    """Every table of the study from the runs' records, each written as ``<name>.csv``: the pooled robot,
    team and progress rows, the evaluation curves, the endpoints (budget schedule) or learning speed
    (period schedule), per-seed values, results, tests, the learner's diagnostics and phase one."""
    raw = collect_tables(records, SPEC_COLUMNS)
    robots, teams, progress = raw.get("robots", []), raw.get("teams", []), raw.get("progress", [])
    for row in robots + teams + progress + raw.get("diagnostics", []) + raw.get("phase_one", []):
        row["method"] = method_of(row)
    for name, rows in (("robots", robots), ("teams", teams), ("progress", progress)):
        atomic_write_csv(out / f"{name}.csv", rows)
    t: dict[str, Any] = {"budget_mode": bool(getattr(args, "budget", 0))}
    t["eval_curve_per_seed"] = curve_seeds = tables.eval_curve_seed_table(robots, teams, args.max_steps, progress)
    t["eval_curve"] = tables.eval_curve_table(curve_seeds)
    t["endpoints"] = []
    if t["budget_mode"]:  # the pre-registered endpoints and their three families of tests
        speed, speed_seeds = [], []
        t["endpoints"] = endpoints.endpoint_table(curve_seeds, robots, args.budget, raw.get("diagnostics", []))
        t["tests"] = headline.endpoint_tests(t["endpoints"], smoke=args.quick)
    else:
        speed, speed_seeds = tables.speed_tables(curve_seeds, censor=args.train_periods + max(1, args.eval_every))
    t["learning_speed"] = speed
    t["per_seed"] = seeds = tables.seed_table(curve_seeds, robots, speed_seeds)
    t["results"] = tables.results_table(seeds)
    periods = max([r["period"] for r in robots if r["phase"] == "train"], default=0) + 1
    t["train_curves"] = tables.train_curves_table(robots, max(1, (args.train_periods or periods) // 10))
    if not t["budget_mode"]:
        t["tests"] = stats.adjust(tables.tests_table(seeds, robots), family="crowd summary", smoke=args.quick)
    t["diagnostics"] = learner.diagnostics_table(raw.get("diagnostics", []))
    t["phase_one"] = learner.phase_one_table(raw.get("phase_one", []))
    for name in ("eval_curve_per_seed", "eval_curve", "learning_speed", "endpoints", "per_seed", "results",
                 "train_curves", "tests", "diagnostics", "phase_one"):
        if t[name] or name not in ("diagnostics", "phase_one", "endpoints", "learning_speed"):
            atomic_write_csv(out / f"{name}.csv", t[name])
    return t


def _write_figures(out: Path, records: list[Mapping], args: Namespace, t: Mapping[str, Any]
                   ) -> tuple[dict[str, str], str]:
    """The study's figures (learning curves, final bars, congestion, replays); their keys and the replay note."""
    figs = {}
    if t["budget_mode"]:
        from experiments.crowd.args import EVAL_ROBOT_EPISODES

        per_point = (f"{args.eval_episodes} held-out tasks per point" if args.eval_episodes else
                     f"about {EVAL_ROBOT_EPISODES} held-out robot-episodes per point")
        key = figures.steps_figure(out, t["eval_curve"], per_point, args.budget)
        if key:
            figs["steps"] = key
    else:
        learning = figures.learning_figure(out, t["eval_curve"], t["train_curves"], t["learning_speed"],
                                           args.eval_every, args.eval_episodes)
        if learning:
            figs["learning"] = learning
    experience = figures.experience_figure(out, t["eval_curve"])
    if experience:
        figs["experience"] = experience
    figs.update(figures.final_bars(out, t["results"], t["per_seed"]))
    figs.update(figures.congestion_figures(out, t["results"]))
    replay_figs, replay_note = figures.replay_figures(out, records, make_gif=not args.no_gif)
    figs.update(replay_figs)
    return figs, replay_note


def heldout_counts(records: Sequence[Mapping]) -> dict[str, int]:
    """Over all runs: evaluation tasks, and those that coincide with a training task of their run."""
    held = [r["result"].get("heldout") or {} for r in records]
    return {"eval_tasks": sum(h.get("eval_tasks", 0) for h in held),
            "seen_in_training": sum(h.get("seen_in_training", 0) for h in held)}


def terminal_table(summary: Mapping[str, Any]) -> str:
    """The short results table printed at the end of a run (a smoke run says so first)."""
    head = ["method", "scenario", "density", "robots", "completion", "steps to goal", "robot contacts",
            "team success"]
    rows = [[shown(r["method"]), r["scenario"], f"{100 * r['density']:g} %", r["n_agents"],
             *(fmt_metric(r, m) for m in ("completion", "steps_to_goal", "contacts_robot", "team_success"))]
            for r in summary["results"]]
    table = markdown_table(head, rows)
    if summary.get("quick"):
        return ("SMOKE RUN (--quick): a tiny budget that tests the pipeline; these numbers mean nothing.\n" + table)
    return "Final greedy evaluation (means over seeds, 95 % t-intervals); the answer is in the report.\n" + table
