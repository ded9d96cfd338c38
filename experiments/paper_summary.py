"""The words of the paper reproduction's ``summary.md`` and its terminal table: every verdict is computed
from the result and test tables of :mod:`experiments.paper_report`."""

from __future__ import annotations

import math
from argparse import Namespace
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from experiments import report
from experiments.paper_report import METRICS


def _get(tests: list[Mapping], comparison: str, density: float, metric: str, unit: str = "seed") -> Mapping:
    for t in tests:
        if (t["comparison"], t["density"], t["metric"], t["unit"]) == (comparison, density, metric, unit):
            return t
    return {}


def claim(test: Mapping, want: str, alpha: float = 0.05) -> str:
    """The verdict on one claim: ``reproduced``, ``same direction, not significant``, ``not reproduced
    (...)`` or ``untestable``; ``want`` is the direction the paper claims (``"lower"``/``"higher"``)."""
    diff = test.get("diff", math.nan)
    p = test.get("paired_p", math.nan)
    p = p if np.isfinite(p) else test.get("welch_p", math.nan)
    if not np.isfinite(diff):
        return "untestable (no data)"
    right = diff < 0 if want == "lower" else diff > 0
    if not right:
        return "not reproduced (no difference)" if diff == 0 else "not reproduced (opposite direction)"
    if not np.isfinite(p):
        return "same direction, too few seeds to test"
    return "reproduced" if p < alpha else "same direction, not significant"


def summary_markdown(
    results: list[Mapping],
    tests: list[Mapping],
    strategies: Sequence[str],
    densities: Sequence[float],
    args: Namespace,
    fig7_how: str,
) -> str:
    lines = [
        "# Paper reproduction: PQA vs RA, one robot among static obstacles (Fig. 5-7)",
        "",
        f"Protocol: {args.seeds} world(s) per density x {args.start_points} start points x {args.periods} "
        f"training periods, at most {args.max_steps} steps a period, curriculum of start distances up "
        f"to {args.final_distance:g}; strategies {', '.join(strategies)}; densities "
        f"{', '.join(f'{100 * d:g} %' for d in densities)}. Intervals: 95 % Student-t over seeds; "
        "tests: paired t over seeds (same maps, goals and starts for every strategy), with the "
        "per-task view (seed x start point) beside it.",
        "",
        "## Results",
        "",
    ]
    head = ["density", "strategy", "seeds"] + [METRICS[m][0] for m in METRICS]
    rows = [
        [f"{100 * r['density']:g} %", r["strategy"], r["seeds"]] + [report.fmt_metric(r, m) for m in METRICS]
        for r in results
    ]
    lines += [report.markdown_table(head, rows), ""]
    lines += ["## Verdict", ""]
    if "pqa" in strategies and "ra" in strategies:
        for d in densities:
            for m, what in (
                ("steps_completed", "PQA needs fewer steps to complete the task than RA"),
                ("steps_completed_final", "... at the final distance, where every period is equally long"),
                ("steps_per_completion", "PQA needs fewer training steps per completion than RA"),
                ("completion_pct", "PQA completes the task more often than RA"),
                ("completion_final_pct", "... at the final distance"),
            ):
                t, tt = _get(tests, "pqa vs ra", d, m), _get(tests, "pqa vs ra", d, m, "task")
                lines.append(
                    f"- {100 * d:g} %: *{what}*: **{claim(t, METRICS[m][1])}**. PQA - RA = "
                    f"{report.fmt_diff(t)}"
                    f" (paired p = {t.get('paired_p', math.nan):.2g} over {int(t.get('n_a', 0))} seeds;"
                    f" over {int(tt.get('n_a', 0))} tasks: {claim(tt, METRICS[m][1])}, "
                    f"p = {tt.get('paired_p', math.nan):.2g})."
                )
    else:
        lines.append("- PQA vs RA: not run (give both in --strategies).")
    if len(densities) >= 2:
        hi_d, lo_d = max(densities), min(densities)
        for s in strategies:
            t = _get(tests, f"{s}: density {hi_d:g} vs {lo_d:g}", hi_d, "steps_completed")
            lines.append(
                f"- {s}: *the denser world ({100 * hi_d:g} %) needs more steps to complete the task than "
                f"{100 * lo_d:g} %*: **{claim(t, 'higher')}** (difference {report.fmt_diff(t)}, "
                f"Welch p = {t.get('welch_p', math.nan):.2g})."
            )
    if "boltzmann" in strategies and "pqa" in strategies:
        for d in densities:
            t = _get(tests, "pqa vs boltzmann", d, "completion_pct")
            lines.append(
                f"- {100 * d:g} %: ablation, PQA's prior against eq. 4 alone (boltzmann): completion "
                f"% PQA - boltzmann {report.verdict(t)}."
            )
    lines += [
        "",
        "## Reading",
        "",
        *_reading(results, strategies),
        "",
        fig7_how,
        "",
        "## Files",
        "",
        "- tables: `periods.csv` (every training period), `eval.csv` (greedy period per run), "
        "`per_seed.csv`, `per_task.csv`, `results.csv`, `tests.csv`",
        "- figures: `fig5_steps.png`, `fig6_completion.png`, `fig6_completion_curve.png`, "
        "`learning_curves.png`, `fig7_trajectory.png`",
        "- `config.json`: arguments, env config per density, every run's spec and seeds, package "
        "versions, git revision; `runs/`: one result file per finished run",
        "",
    ]
    return "\n".join(lines)


def _reading(results: list[Mapping], strategies: Sequence[str]) -> list[str]:
    """Plain-words notes computed from the results: what ends the periods, and how far the completed
    periods started (the curriculum makes a strategy that only completes short periods look fast)."""
    out = []
    for r in results:
        out.append(
            f"- {r['strategy']} at {100 * r['density']:g} %: {r['completion_pct']:.1f} % of periods "
            f"completed, {r['collision_pct']:.1f} % ended in a collision, {r['timeout_pct']:.1f} % at "
            f"the step limit; the completed periods started on average {r['distance_completed']:.0f} units "
            f"from the goal (the curriculum runs from the first to the final distance); greedy path after "
            f"training reached the goal in {100 * r['eval_success']:.0f} % of tasks."
        )
    by = {(r["strategy"], r["density"]): r for r in results}
    for d in sorted({r["density"] for r in results}):
        pqa, ra = by.get(("pqa", d)), by.get(("ra", d))
        if not (pqa and ra) or not np.isfinite(pqa["distance_completed"] * ra["distance_completed"]):
            continue
        ratio = ra["distance_completed"] / pqa["distance_completed"]
        if ratio < 0.9:
            out.append(
                f"- {100 * d:g} %: RA's completed periods started {ra['distance_completed']:.0f} units from the "
                f"goal on average, PQA's {pqa['distance_completed']:.0f}: RA completes mostly the short, early "
                "periods of the curriculum, so its mean steps over completed periods is short by selection, "
                "not by skill; the final-distance rows compare equally long tasks."
            )
        if np.isfinite(ra["efficiency_completed"] * pqa["efficiency_completed"]):
            more = "more" if ra["efficiency_completed"] > pqa["efficiency_completed"] else "less"
            out.append(
                f"- {100 * d:g} %: the completed periods' path efficiency (A* length / path flown) is "
                f"{ra['efficiency_completed']:.2f} for RA and {pqa['efficiency_completed']:.2f} for PQA: RA's "
                f"completions are {more} direct"
                + (" (a wandering random walk crashes before it arrives, so RA only completes the lucky, "
                   "near-straight runs, while PQA also survives and completes winding ones)" if more == "more"
                   else "") + "."
            )
        else:
            out.append(
                f"- {100 * d:g} %: RA's and PQA's completed periods started about equally far from the goal "
                f"({ra['distance_completed']:.0f} and {pqa['distance_completed']:.0f} units), so their step "
                "counts compare like with like."
            )
    return out


def terminal_table(summary: Mapping[str, Any]) -> str:
    """The short results table printed at the end of a run."""
    head = ["density", "strategy", "completion %", "steps (completed)", "steps / completion", "greedy ok"]
    rows = [
        [
            f"{100 * r['density']:g} %",
            r["strategy"],
            report.fmt_metric(r, "completion_pct"),
            report.fmt_metric(r, "steps_completed"),
            report.fmt_metric(r, "steps_per_completion"),
            f"{100 * r['eval_success']:.0f} %",
        ]
        for r in summary["results"]
    ]
    return report.markdown_table(head, rows)
