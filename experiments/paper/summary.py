"""The words of the paper reproduction's ``summary.md`` and its terminal table, one function per section;
every verdict is computed from the result and test tables of :mod:`experiments.paper.tables`."""

from __future__ import annotations

from argparse import Namespace
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from experiments import stats
from experiments.learning_speed import DEFINITION, speed_markdown
from experiments.paper.metrics import LABELS, METRICS
from experiments.paper.tables import density_comparison, find_test
from experiments.tables import caption, fmt_diff, fmt_metric, markdown_table, opening, plural

CLAIMS = (
    ("steps_completed", "PQA needs fewer steps to complete the task than RA (conditional: completed periods)"),
    ("steps_completed_final", "... at the final distance, where every period is equally long (conditional)"),
    ("steps_both_completed", "... over the periods both completed (the same tasks, unbiased)"),
    ("steps_per_completion", "PQA needs fewer training steps per completion than RA"),
    ("completion_pct", "PQA completes the task more often than RA"),
    ("completion_final_pct", "... at the final distance"),
    ("eval_success", "(Fig. 7) PQA's learned path, flown greedily, reaches the goal more often than RA's"),
)


def claim(test: Mapping, want: str) -> str:
    """The verdict on one claim of the paper (``want``: the direction it claims, ``"lower"`` or
    ``"higher"``): ``reproduced`` or ``contradicted`` only from a significant test over at least
    ``stats.MIN_UNITS`` units; else ``not reproduced (no detectable difference)`` or ``no verdict``."""
    d = stats.decision(test)
    if d == "smoke run":
        return "no verdict (smoke run)"
    if d == "no data":
        return "untestable (no data)"
    if d == "too few units":
        return f"no verdict ({int(test.get('n', 0))} units, fewer than {stats.MIN_UNITS})"
    if d == "no detectable difference":
        return "not reproduced (no detectable difference)"
    return "reproduced" if d == want else "contradicted (significant, opposite direction)"


AGGREGATION = ("Each cell: the mean over seeds of one value per seed (a seed's value pools the periods of all its "
               "start points), with its 95 % t-interval over seeds in brackets; [n/a]: one seed, "
               "no interval; \"(k of n seeds)\": the metric was undefined for the other seeds (a conditional metric "
               "of a seed that completed no period).")


def header(args: Namespace, strategies: Sequence[str], densities: Sequence[float],
           family: Mapping[str, int]) -> list[str]:
    lines = opening("Paper reproduction: PQA vs RA, one robot among static obstacles (Fig. 5-7)", args.quick,
                    args.seeds, stats.MIN_UNITS)
    lines += [
        f"Protocol: {plural(args.seeds, 'world')} per density x {plural(args.start_points, 'start point')} x "
        f"{plural(args.periods, 'training period')}, at most {args.max_steps} steps a period, curriculum of start "
        f"distances up to {args.final_distance:g}; strategies {', '.join(strategies)}; densities "
        f"{', '.join(f'{100 * d:g} %' for d in densities)}. Before the first period, every "
        f"{plural(args.eval_every, 'period')} and after the last, a frozen copy of each learner flies "
        f"{plural(args.eval_episodes, 'held-out greedy period')} from the final distance (the same for every "
        "strategy and evaluation point; no effect on training).",
        "",
        "**Statistics.** The unit is the seed (one world; every strategy meets the same maps, goals and starts): "
        "each metric is reduced to one value per seed (its start points pooled), then averaged over seeds with a "
        "95 % t-interval over seeds, clipped to the metric's range; rates get it too, "
        "not a Wilson interval over periods, since the periods of one learner are not independent trials. Tests "
        "are paired over the seeds of the table (the paired t-test primary, the Wilcoxon signed-rank p beside "
        "it), with the per-task view (seed x start point) beside them; Holm's correction for multiple tests runs "
        f"within two families per view -- the paper's claims (PQA against RA in the default arm) and every other "
        f"test ({_family(family)}, `tests.csv` columns `family`, `p_holm`, `mde`); a verdict needs a "
        f"Holm-adjusted p below {stats.ALPHA:g} and at least {stats.MIN_UNITS} units, and every claim states the "
        "smallest difference its test detects with 80 % power at its family's most stringent Holm level. "
        f"{plural(args.seeds, 'world')} per density: a verdict over worlds needs at least {stats.MIN_UNITS}; the "
        f"per-task view has {args.seeds * args.start_points} units per density. Metrics marked "
        "*conditional* average only the completed periods and favour a strategy that completes mostly short ones; "
        "training steps per completion and the steps over the periods both strategies completed are their "
        "unbiased complements.",
        "",
    ]
    return lines


def _family(sizes: Mapping[str, int]) -> str:
    return "; ".join(f"{what}: {plural(sizes.get(f'{what} {u}', 0), 'test')} in the {u} view"
                     for what in ("the paper's claims", "arms and ablations") for u in ("seed", "task"))


def speed_section(speed: Sequence[Mapping], tests: Sequence[Mapping], densities: Sequence[float]) -> list[str]:
    lines = ["## Learning speed (greedy evaluation curve)", "", f"{DEFINITION} The score is the greedy success rate "
             "on the held-out periods (start points pooled per seed); `learning_curves.png` shows the curves, "
             "`eval_curve.csv` the numbers.", ""]
    for d in densities:
        rows = [r for r in speed if r["density"] == d]
        if rows:
            lines += [*caption(f"{100 * d:g} % obstacles. Plateau and target: means over seeds of the greedy "
                               "success rate; periods to target: mean over seeds with its 95 % t-interval "
                               "over seeds."),
                      speed_markdown(rows, "strategy"), ""]
            t = find_test(tests, "pqa vs ra", d, "periods_to_target")
            if t:
                lines += [f"- *PQA learns faster than RA* (fewer periods to target): **{claim(t, 'lower')}**. PQA - RA "
                          f"= {fmt_diff(t)} ({stats.p_text(t)}; over {plural(int(t.get('n', 0)), 'seed')}).", ""]
    return lines


def results_section(results: Sequence[Mapping]) -> list[str]:
    head = ["density", "strategy", "seeds"] + [METRICS[m][0] for m in METRICS]
    rows = [[f"{100 * r['density']:g} %", r["strategy"], r["seeds"]] + [fmt_metric(r, m) for m in METRICS]
            for r in results]
    return ["## Results", "", *caption(AGGREGATION), markdown_table(head, rows), ""]


def _mde(t: Mapping) -> str:
    v = t.get("mde", float("nan"))
    return f"smallest detectable {v:.3g}" if np.isfinite(v) else "smallest detectable: n/a"


def _claim_line(tests: Sequence[Mapping], d: float, metric: str, what: str) -> str:
    t, tt = find_test(tests, "pqa vs ra", d, metric), find_test(tests, "pqa vs ra", d, metric, "task")
    want = LABELS[metric][1]
    matched = f"; {plural(int(t['periods']), 'period')} both completed" if "periods" in t else ""
    return (f"- {100 * d:g} %: *{what}*: **{claim(t, want)}**. PQA - RA = {fmt_diff(t)} ({stats.p_text(t)}; "
            f"{_mde(t)}; over {plural(int(t.get('n', 0)), 'seed')}{matched}. Over "
            f"{plural(int(tt.get('n', 0)), 'task')}: {claim(tt, want)}, {stats.p_text(tt)}; {_mde(tt)}).")


def verdict_section(tests: Sequence[Mapping], strategies: Sequence[str], densities: Sequence[float]) -> list[str]:
    lines = ["## Verdict", ""]
    if "pqa" in strategies and "ra" in strategies:
        lines += [_claim_line(tests, d, m, what) for d in densities for m, what in CLAIMS]
    else:
        lines.append("- PQA vs RA: not run (give both in --strategies).")
    if len(densities) >= 2:
        hi_d, lo_d = max(densities), min(densities)
        for s in strategies:
            t = find_test(tests, density_comparison(s, hi_d, lo_d), hi_d, "steps_completed")
            lines.append(f"- {s}: *the denser world ({100 * hi_d:g} %) needs more steps to complete the task than "
                         f"{100 * lo_d:g} %* (conditional: completed periods; unpaired, the maps differ): "
                         f"**{claim(t, 'higher')}** (difference {fmt_diff(t)}, {stats.p_text(t)}).")
    if "boltzmann" in strategies and "pqa" in strategies:
        for d in densities:
            t = find_test(tests, "pqa vs boltzmann", d, "completion_pct")
            lines.append(f"- {100 * d:g} %: ablation, PQA's prior against eq. 4 alone (boltzmann): completion % "
                         f"PQA - boltzmann: {stats.verdict(t)}.")
    return lines + [""]


def _where(r: Mapping) -> str:
    d = r["distance_completed"]
    if not np.isfinite(d):
        return "no period was completed"
    return (f"the completed periods started on average {d:.0f} units from the goal (the curriculum runs from the "
            "first to the final distance)")


def reading(results: Sequence[Mapping]) -> list[str]:
    """Plain-words notes computed from the results: what ends the periods, and how far the completed
    periods started (the curriculum makes a strategy that only completes short periods look fast)."""
    out = ["## Reading", "", "Means over seeds.", ""]
    for r in results:
        greedy = (f"{100 * r['eval_success']:.0f} % of the held-out periods" if np.isfinite(r["eval_success"])
                  else "not measured")
        out.append(f"- {r['strategy']} at {100 * r['density']:g} %: {r['completion_pct']:.1f} % of periods "
                   f"completed, {r['collision_pct']:.1f} % ended in a collision, {r['timeout_pct']:.1f} % at the step "
                   f"limit; {_where(r)}; greedy success after training {greedy}.")
    by = {(r["strategy"], r["density"]): r for r in results}
    for d in sorted({r["density"] for r in results}):
        pqa, ra = by.get(("pqa", d)), by.get(("ra", d))
        if pqa and ra:
            out += _distance_note(d, pqa, ra)
    return out + [""]


def _distance_note(d: float, pqa: Mapping, ra: Mapping) -> list[str]:
    if not np.isfinite(pqa["distance_completed"] * ra["distance_completed"]):
        return []
    ratio = ra["distance_completed"] / pqa["distance_completed"]
    if ratio >= 0.9:
        return [f"- {100 * d:g} %: RA's and PQA's completed periods started about equally far from the goal "
                f"({ra['distance_completed']:.0f} and {pqa['distance_completed']:.0f} units), so their step counts "
                "compare like with like."]
    out = [f"- {100 * d:g} %: RA's completed periods started {ra['distance_completed']:.0f} units from the goal on "
           f"average, PQA's {pqa['distance_completed']:.0f}: RA completes mostly the short, early periods of the "
           "curriculum, so its mean steps over completed periods is short by selection, not by skill; the "
           "final-distance rows compare equally long tasks."]
    if np.isfinite(ra["efficiency_completed"] * pqa["efficiency_completed"]):
        more = ra["efficiency_completed"] > pqa["efficiency_completed"]
        out.append(f"- {100 * d:g} %: the completed periods' path efficiency (A* length / path flown) is "
                   f"{ra['efficiency_completed']:.2f} for RA and {pqa['efficiency_completed']:.2f} for PQA: RA's "
                   f"completions are {'more' if more else 'less'} direct.")
    return out


ARM_METRICS = ("eval_success", "completion_final_pct", "steps_completed_final", "steps_per_completion")


def arms_section(tests: Sequence[Mapping], strategies: Sequence[str], densities: Sequence[float],
                 args: Namespace) -> list[str]:
    """Each arm against its strategy's default arm: the sensor layout, the rank rule, the training schedule."""
    from experiments.paper.spec import base_arm

    arms = [s for s in strategies if base_arm(s) != s]
    if not arms:
        return []
    schedule = ("two-phase (goal approach and static avoidance first in their own sub-task worlds, "
                f"{args.phase_one_periods} periods each, then the curriculum with the coordinator learning and the "
                f"behaviours {'frozen' if args.phase_two == 'frozen' else 'fine-tuned'})"
                if args.training == "two_phase" else "online")
    lines = ["## Arms: sensing, rank lists, training schedule", "",
             f"The default arm: the paper's sensing (`{args.sensor_layout}` layout), the paper's rank lists, "
             f"{schedule} training. Each other arm changes one thing: `[sensor_layout=...]` the other ray layout, "
             "`[rank_rule=bisector]` ranks by the bisector rule instead of the two fixed lists, `+online` / "
             "`+two_phase` the other schedule. Training steps count phase one's. Paired over seeds with the "
             "same strategy's default arm (and PQA with RA inside each arm):", ""]
    for a in arms:
        for ref in dict.fromkeys([base_arm(a), a.replace("pqa", "ra", 1)]):
            if ref == a or ref not in strategies:
                continue
            for d in densities:
                parts = []
                for m in ARM_METRICS:
                    t = find_test(tests, f"{a} vs {ref}", d, m)
                    if t:
                        parts.append(f"{METRICS[m][0]}: {stats.verdict(t)}")
                if parts:
                    lines.append(f"- {100 * d:g} %, {a} - {ref}: " + "; ".join(parts) + ".")
    return lines + [""]


def files_section(fig7_how: str, provenance_note: str) -> list[str]:
    return [
        fig7_how, "", "## Files and provenance", "",
        "- tables: `periods.csv` (every training period), `eval.csv` (every held-out greedy period), "
        "`eval_curve_per_seed.csv`, `eval_curve.csv`, `learning_speed.csv`, `per_seed.csv`, `per_task.csv`, "
        "`results.csv`, `tests.csv`",
        "- figures: `fig5_steps.png`, `fig6_completion.png`, `learning_curves.png` (greedy curves and training "
        "completion), `fig7_trajectory.png`; `report.html` holds this text with every figure in one file",
        "- `config.json`: arguments, env config per density, the full resolved config of every strategy's learner, "
        "every run's spec and seeds, package versions, git revision; `identity.json`: the arguments that decide "
        "the results (`--out` this directory resumes only with the same); `runs/`: one result file per finished run",
        f"- {provenance_note}", "",
    ]


def summary_markdown(results: list[Mapping], tests: list[Mapping], speed: list[Mapping], strategies: Sequence[str],
                     densities: Sequence[float], args: Namespace, fig7_how: str, provenance_note: str) -> str:
    """The whole ``summary.md``: the sections above in order."""
    family = {f"{what} {u}": max((int(t.get("family_size", 0)) for t in tests
                                  if t.get("unit") == u and t.get("family", "").startswith(what)), default=0)
              for u in ("seed", "task") for what in ("the paper's claims", "arms and ablations")}
    lines = [*header(args, strategies, densities, family), *speed_section(speed, tests, densities),
             *results_section(results), *verdict_section(tests, strategies, densities),
             *arms_section(tests, strategies, densities, args), *reading(results),
             *files_section(fig7_how, provenance_note)]
    return "\n".join(lines)


def terminal_table(summary: Mapping[str, Any]) -> str:
    """The short results table printed at the end of a run."""
    head = ["density", "strategy", "completion %", "steps (completed)", "steps / completion", "greedy ok"]
    rows = [[f"{100 * r['density']:g} %", r["strategy"], fmt_metric(r, "completion_pct"),
             fmt_metric(r, "steps_completed"), fmt_metric(r, "steps_per_completion"),
             f"{100 * r['eval_success']:.0f} %"] for r in summary["results"]]
    return markdown_table(head, rows)
