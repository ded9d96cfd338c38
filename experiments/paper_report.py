"""Tables, figures and the written verdict of ``python -m experiments.paper`` (Fig. 5-7 analogues).

Order of work: the tidy tables (``periods.csv``, ``eval.csv``, ``per_seed.csv``, ``per_task.csv``,
``results.csv``, ``tests.csv``) are written first, then the figures, then ``summary.md``; every number in
the summary is computed here from those tables.

Metrics, per (strategy, density) and *unit* (a seed: one world with its start points pooled; or a task:
one start point of one world, the finer unit used as a second view):

* ``completion_pct`` -- percent of training periods that reached the goal (Fig. 6);
* ``steps_completed`` -- mean steps of the periods that reached the goal (Fig. 5, the literal reading);
* ``completion_final_pct``, ``steps_completed_final`` -- the same two, over the periods of the
  curriculum's hold phase only (every start at the final distance): the comparison at equal task length,
  free of the bias that a strategy completing mostly the early, short periods has short completions;
* ``steps_per_completion`` -- all training steps / completed periods (the learning cost of one success);
* ``first_completion_steps`` (per-unit tables only) -- training steps spent before the first completion
  (censored at the total when a task never completed; the count of such tasks is reported);
* ``eval_success`` -- the greedy period after training reached the goal.
"""

from __future__ import annotations

import math
from argparse import Namespace
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from experiments import plots, report
from experiments.runner import atomic_write_csv, atomic_write_text, collect_tables, spec_dict

SPEC_COLUMNS = ("strategy", "density", "seed", "start_point")
METRICS = {
    "completion_pct": ("completion % of training periods", "higher"),
    "steps_completed": ("mean steps of completed periods", "lower"),
    "completion_final_pct": ("completion % at the final distance", "higher"),
    "steps_completed_final": ("mean steps of completed periods at the final distance", "lower"),
    "steps_per_completion": ("training steps per completed period", "lower"),
    "eval_success": ("greedy path after training reached the goal (fraction)", "higher"),
}


def write_run_config(out: Path, args: Namespace, specs: Sequence[Any]) -> Path:
    """``config.json``: arguments, the env config of each density, every run's spec and seeds."""
    from experiments.paper import make_env, task_seeds

    envs = {}
    for spec in specs:
        if str(spec.density) not in envs:
            envs[str(spec.density)] = make_env(spec).config.to_dict()
    runs = [
        {"spec": spec_dict(s), "seeds": {k: v for k, v in task_seeds(s).items() if k != "periods"}}
        for s in specs
    ]
    return report.write_config(out, "paper", vars(args), env_config=envs, runs=runs)


# ---------------------------------------------------------------------------------------- per-unit metrics
def _unit_metrics(periods: list[Mapping], evals: list[Mapping], tasks: int) -> dict[str, float]:
    steps = np.array([r["steps"] for r in periods], float)
    succ = np.array([bool(r["success"]) for r in periods])
    n_succ = int(succ.sum())
    firsts, censored = [], 0
    for _, rows in report.group_by(periods, ["seed", "start_point"]).items():
        rows = sorted(rows, key=lambda r: r["period"])
        hit = [r for r in rows if r["success"]]
        if hit:
            firsts.append(hit[0]["cum_steps"] - hit[0]["steps"])
        else:
            firsts.append(rows[-1]["cum_steps"])
            censored += 1
    outcomes = [r["outcome"] for r in periods]
    final = np.array([bool(r["at_final"]) for r in periods])
    return {
        "tasks": tasks,
        "periods": len(periods),
        "completion_pct": 100.0 * float(succ.mean()) if len(succ) else math.nan,
        "collision_pct": 100.0 * outcomes.count("collision") / max(len(outcomes), 1),
        "timeout_pct": 100.0 * outcomes.count("timeout") / max(len(outcomes), 1),
        "steps_completed": float(steps[succ].mean()) if n_succ else math.nan,
        "distance_completed": float(np.mean([r["start_goal_distance"] for r in periods if r["success"]]))
        if n_succ
        else math.nan,
        "steps_per_completion": float(steps.sum() / n_succ) if n_succ else math.nan,
        "efficiency_completed": report.nanmean(float(r["path_efficiency"]) for r in periods
                                               if r["success"] and r["path_efficiency"] is not None),
        "completion_final_pct": 100.0 * float(succ[final].mean()) if final.any() else math.nan,
        "steps_completed_final": float(steps[succ & final].mean()) if (succ & final).any() else math.nan,
        "first_completion_steps": float(np.mean(firsts)) if firsts else math.nan,
        "never_completed_tasks": censored,
        "eval_success": float(np.mean([bool(r["success"]) for r in evals])) if evals else math.nan,
        "train_steps": float(steps.sum()),
    }


def unit_table(periods: list[Mapping], evals: list[Mapping], unit: Sequence[str]) -> list[dict[str, Any]]:
    """One row of metrics per (strategy, density, *unit) group."""
    keys = ["strategy", "density", *unit]
    ev = report.group_by(evals, keys)
    rows = []
    for key, grp in report.group_by(periods, keys).items():
        n_tasks = len({(r["seed"], r["start_point"]) for r in grp})
        rows.append({**dict(zip(keys, key)), **_unit_metrics(grp, ev.get(key, []), n_tasks)})
    return rows


def results_table(units: list[Mapping]) -> list[dict[str, Any]]:
    """Mean and 95 % CI over seeds of every metric, per (strategy, density)."""
    rows = []
    for (strategy, density), grp in report.group_by(units, ["strategy", "density"]).items():
        row: dict[str, Any] = {"strategy": strategy, "density": density, "seeds": len(grp)}
        for m in METRICS:
            mean, lo, hi, n = report.mean_ci([g[m] for g in grp])
            row.update({m: mean, f"{m}_lo": lo, f"{m}_hi": hi, f"{m}_n": n})
        for m in ("collision_pct", "timeout_pct", "distance_completed", "efficiency_completed"):
            row[m] = report.nanmean(g[m] for g in grp)
        row["never_completed_tasks"] = int(sum(g["never_completed_tasks"] for g in grp))
        rows.append(row)
    return rows


def _paired(
    units: list[Mapping], unit: Sequence[str], a: str, b: str, density: float, metric: str
) -> dict[str, float]:
    by = {(r["strategy"], *[r[u] for u in unit]): r[metric] for r in units if r["density"] == density}
    common = sorted({k[1:] for k in by if k[0] == a} & {k[1:] for k in by if k[0] == b})
    return report.compare([by[(a, *k)] for k in common], [by[(b, *k)] for k in common], paired=True)


def tests_table(
    seed_units: list[Mapping],
    task_units: list[Mapping],
    strategies: Sequence[str],
    densities: Sequence[float],
) -> list[dict[str, Any]]:
    """PQA vs RA (and the ablation pairs) per density and metric, paired over seeds and over tasks;
    and, per strategy, the dense world against the sparse one (unpaired, maps differ)."""
    pairs = [
        (a, b)
        for a, b in (("pqa", "ra"), ("boltzmann", "ra"), ("pqa", "boltzmann"))
        if a in strategies and b in strategies
    ]
    rows = []
    for a, b in pairs:
        for d in densities:
            for m in METRICS:
                for unit_name, units, unit in (
                    ("seed", seed_units, ["seed"]),
                    ("task", task_units, ["seed", "start_point"]),
                ):
                    res = _paired(units, unit, a, b, d, m)
                    rows.append(
                        {
                            "comparison": f"{a} vs {b}",
                            "density": d,
                            "metric": m,
                            "unit": unit_name,
                            **res,
                            "verdict": report.verdict(res),
                        }
                    )
    if len(densities) >= 2:
        lo_d, hi_d = min(densities), max(densities)
        for s in strategies:
            for m in ("steps_completed", "steps_per_completion", "completion_pct"):
                hi = [r[m] for r in seed_units if r["strategy"] == s and r["density"] == hi_d]
                lo = [r[m] for r in seed_units if r["strategy"] == s and r["density"] == lo_d]
                res = report.compare(hi, lo)
                rows.append(
                    {
                        "comparison": f"{s}: density {hi_d:g} vs {lo_d:g}",
                        "density": hi_d,
                        "metric": m,
                        "unit": "seed",
                        **res,
                        "verdict": report.verdict(res),
                    }
                )
    return rows


# ---------------------------------------------------------------------------------------- figures
def _bars(results: list[Mapping], metric: str) -> dict[str, dict[str, tuple[float, float, float]]]:
    out: dict[str, dict[str, tuple[float, float, float]]] = {}
    for r in results:
        out.setdefault(f"{100 * r['density']:g} % obstacles", {})[r["strategy"]] = (
            r[metric],
            r[f"{metric}_lo"],
            r[f"{metric}_hi"],
        )
    return out


def curves(periods: list[Mapping], value: str, window: int) -> dict[str, dict[str, tuple]]:
    """Per density panel and strategy: windowed mean of ``value`` per seed, then mean and CI over seeds."""
    panels: dict[str, dict[str, tuple]] = {}
    for (strategy, density), grp in report.group_by(periods, ["strategy", "density"]).items():
        per_seed = report.group_by(grp, ["seed"])
        n_periods = max(r["period"] for r in grp) + 1
        starts = list(range(0, n_periods, window))
        x, m, lo, hi = [], [], [], []
        for w0 in starts:
            vals = [
                report.nanmean([float(r[value]) for r in rows if w0 <= r["period"] < w0 + window])
                for rows in per_seed.values()
            ]
            mean, l_, h_, _ = report.mean_ci(vals)
            x.append(w0 + min(window, n_periods - w0) / 2)
            m.append(mean if value != "success" else 100 * mean)
            lo.append(l_ if value != "success" else 100 * l_)
            hi.append(h_ if value != "success" else 100 * h_)
        panels.setdefault(f"{100 * density:g} % obstacles", {})[strategy] = (x, m, lo, hi)
    return panels


def _trajectory(out: Path, records: list[Mapping], evals: list[Mapping]) -> tuple[Path | None, str]:
    """Fig. 7: the greedy PQA path at the lowest density; the first run (seed, start point order) whose
    greedy path reached the goal, else the first run. Returns the picture and a sentence saying which."""
    cands = [r for r in records if r["spec"]["strategy"] == "pqa"]
    if not cands:
        return None, "no PQA run, so no Fig. 7."
    d = min(r["spec"]["density"] for r in cands)
    cands = sorted(
        (r for r in cands if r["spec"]["density"] == d),
        key=lambda r: (r["spec"]["seed"], r["spec"]["start_point"]),
    )
    ok = [r for r in cands if r["result"]["tables"]["eval"][0]["success"]]
    pick = ok[0] if ok else cands[0]
    ev = pick["result"]["tables"]["eval"][0]
    from types import SimpleNamespace

    obstacles = [SimpleNamespace(**o) for o in pick["result"]["map"]]
    spec = pick["spec"]
    title = (
        f"greedy PQA path, {100 * d:g} % obstacles, seed {spec['seed']}, start point "
        f"{spec['start_point']}: {ev['outcome']} after {ev['steps']} steps"
    )
    path = plots.plot_trajectories(
        obstacles,
        np.asarray(pick["result"]["path"], float),
        np.asarray([pick["result"]["goal"]]),
        out / "fig7_trajectory.png",
        title=title,
        radius=5.0,
    )
    how = (
        f"Fig. 7 shows the first of the {len(cands)} PQA runs at {100 * d:g} % (in seed, start-point "
        f"order) whose greedy path reached its goal; {len(ok)} of {len(cands)} did."
        if ok
        else f"none of the {len(cands)} greedy PQA paths at {100 * d:g} % reached its goal; Fig. 7 shows the "
        "first one as it is."
    )
    return path, how


# ---------------------------------------------------------------------------------------- the report
def build_report(out: Path, records: list[Mapping], args: Namespace) -> dict[str, Any]:
    """Write every table, figure and ``summary.md``; return what the terminal table needs."""
    tables = collect_tables(records, SPEC_COLUMNS)
    periods, evals = tables.get("periods", []), tables.get("eval", [])
    for r in periods:  # the curriculum's hold phase: every strategy flies the same, full distance
        r["at_final"] = r["start_distance"] >= args.final_distance - 1e-6
    atomic_write_csv(out / "periods.csv", periods)
    atomic_write_csv(out / "eval.csv", evals)
    seed_units = unit_table(periods, evals, ["seed"])
    task_units = unit_table(periods, evals, ["seed", "start_point"])
    results = results_table(seed_units)
    strategies = list(dict.fromkeys(r["strategy"] for r in results))
    densities = sorted({r["density"] for r in results})
    tests = tests_table(seed_units, task_units, strategies, densities)
    atomic_write_csv(out / "per_seed.csv", seed_units)
    atomic_write_csv(out / "per_task.csv", task_units)
    atomic_write_csv(out / "results.csv", results)
    atomic_write_csv(out / "tests.csv", tests)

    figs = {}
    figs["fig5"] = plots.plot_bars(
        {"average steps of task completion": _bars(results, "steps_completed"),
         "... at the final distance": _bars(results, "steps_completed_final"),
         "training steps per completed period": _bars(results, "steps_per_completion")},
        out / "fig5_steps.png", "steps", title="Fig. 5 analogue (95 % CI over seeds)")
    figs["fig6"] = plots.plot_bars(
        {"completion % of training periods": _bars(results, "completion_pct"),
         "... at the final distance": _bars(results, "completion_final_pct")},
        out / "fig6_completion.png", "percent", title="Fig. 6 analogue (95 % CI over seeds)")
    window = max(1, args.periods // 10)
    figs["fig6_curve"] = plots.plot_curves(
        curves(periods, "success", window),
        out / "fig6_completion_curve.png",
        "training period",
        f"completion % (windows of {window})",
        ylim=(-2, 102),
    )
    figs["learning"] = plots.plot_curves(
        curves(periods, "steps", window),
        out / "learning_curves.png",
        "training period",
        f"steps per period (windows of {window})",
    )
    fig7, fig7_how = _trajectory(out, records, evals)
    if fig7:
        figs["fig7"] = fig7
    from experiments.paper_summary import summary_markdown

    text = summary_markdown(results, tests, strategies, densities, args, fig7_how)
    note = report.revision_note(records)
    text += f"\n{note}\n" if note else ""
    atomic_write_text(out / "summary.md", text)
    return {"results": results, "tests": tests, "figures": figs}
