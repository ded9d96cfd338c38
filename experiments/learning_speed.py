"""Learning speed from greedy evaluation curves, the number the paper's claim is about (shared by both
studies).

Input: one row per (group, method, seed, evaluation point) with the training periods done before the
evaluation (``period``) and the greedy score there (``value``, higher is better, e.g. completion).
Definitions, per group (a setting: every method in it met the same maps and evaluation tasks):

* the *mean curve* of a method is its score at each evaluation point, averaged over seeds;
* its *plateau* is the mean of its mean curve over the last :data:`PLATEAU_FRACTION` of the evaluation
  points (at least one point);
* the *best* method is the trained method with the highest plateau; the *target* is
  :data:`TARGET_FRACTION` of the best plateau;
* a seed's *periods to target* is the first evaluation point whose score reaches the target; a seed that
  never does is *censored* at ``censor`` (the training budget plus one evaluation interval), so a mean
  over seeds with censored ones is a lower bound, and the paired comparison ranks them as the slowest.

A target of 0 (no method learned anything) makes every curve reach it at once: the speed is then not
measurable and is reported as NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from experiments import stats
from experiments.tables import group_by

PLATEAU_FRACTION = 0.2
TARGET_FRACTION = 0.8


def plateau(values: Sequence[float]) -> float:
    """Mean of the last :data:`PLATEAU_FRACTION` of ``values`` (in evaluation order; at least one)."""
    v = [math.nan if x is None else float(x) for x in values]
    if not v:
        return math.nan
    k = max(1, math.ceil(PLATEAU_FRACTION * len(v)))
    return float(np.nanmean(v[-k:])) if np.isfinite(v[-k:]).any() else math.nan


def first_reaching(periods: Sequence[float], values: Sequence[float], target: float) -> float:
    """The first period whose value reaches ``target``, NaN when none does."""
    for p, v in zip(periods, values):
        if np.isfinite(v) and v >= target - 1e-12:
            return float(p)
    return math.nan


def _mean_curve(rows: list[Mapping]) -> tuple[list[float], list[float]]:
    by = group_by(sorted(rows, key=lambda r: r["period"]), ["period"])
    return [float(k[0]) for k in by], [float(np.nanmean([r["value"] for r in g])) for g in by.values()]


def learning_speed(curve: list[Mapping], group: Sequence[str], censor: float,
                   trained: Sequence[str] | None = None) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """``(speed_rows, seed_rows)``: per (group, method) the plateau, the target, the periods to target of
    the mean curve and the mean over seeds with its bootstrap interval; per (group, method, seed) the
    periods to target (censored values at ``censor``, flagged). ``trained``: the methods that learn (the
    others have one evaluation point and are left out); default every method with two or more points."""
    speed, seeds_out = [], []
    for gkey, grows in group_by(curve, list(group)).items():
        head = dict(zip(group, gkey))
        by_method = group_by(grows, ["method"])
        learners = [m for (m,), rows in by_method.items()
                    if (m in trained if trained is not None else len({r["period"] for r in rows}) > 1)]
        plateaus = {m: plateau(_mean_curve(by_method[(m,)])[1]) for m in learners}
        finite = {m: p for m, p in plateaus.items() if np.isfinite(p)}
        best = max(finite, key=finite.get) if finite else None
        target = TARGET_FRACTION * finite[best] if best else math.nan
        measurable = bool(best) and target > 0
        for m in learners:
            periods, values = _mean_curve(by_method[(m,)])
            per_seed = []
            for (seed,), srows in group_by(by_method[(m,)], ["seed"]).items():
                srows = sorted(srows, key=lambda r: r["period"])
                t = first_reaching([r["period"] for r in srows], [r["value"] for r in srows], target)
                reached = bool(np.isfinite(t))
                value = (t if reached else float(censor)) if measurable else math.nan
                per_seed.append({**head, "method": m, "seed": seed, "periods_to_target": value,
                                 "reached": reached and measurable})
            mean, lo, hi, n = stats.mean_ci((r["periods_to_target"] for r in per_seed), bounds=(0.0, censor))
            speed.append({
                **head, "method": m, "plateau": plateaus[m], "best_method": best,
                "best_plateau": finite.get(best, math.nan) if best else math.nan, "target": target,
                "mean_curve_periods": first_reaching(periods, values, target) if measurable else math.nan,
                "seeds": len(per_seed), "seeds_reached": sum(r["reached"] for r in per_seed),
                "periods_to_target": mean, "periods_to_target_lo": lo, "periods_to_target_hi": hi,
                "periods_to_target_n": n, "censor": float(censor),
            })
            seeds_out += per_seed
    return speed, seeds_out


DEFINITION = (
    f"Plateau: the mean greedy score of a method over the last {100 * PLATEAU_FRACTION:g} % of its evaluation "
    f"points (mean over seeds); target: {100 * TARGET_FRACTION:g} % of the best method's plateau in the setting; "
    "periods to target: the first evaluation point at which a seed's greedy score reaches the target (a seed "
    "that never does counts as the training budget plus one evaluation interval, and such a mean is marked >=: "
    "a lower bound)."
)


def speed_markdown(rows: Sequence[Mapping], method: str = "method") -> str:
    """The learning-speed table of one setting (rows of :func:`learning_speed`, ``method`` the name column)."""
    from experiments.tables import fmt_metric, markdown_table

    head = [method, "plateau", "target", "periods to target (mean curve)", "periods to target (mean over seeds)",
            "seeds that reached it"]
    table = []
    for r in rows:
        if not (np.isfinite(r["target"]) and r["target"] > 0):
            table.append([r[method], f"{r['plateau']:.3g}", "n/a", "not measurable: no method learned", "n/a", "n/a"])
            continue
        name = r[method] + (" (best)" if r[method] == r["best_method"] else "")
        first = f"{r['mean_curve_periods']:g}" if np.isfinite(r["mean_curve_periods"]) else "not reached"
        mean = (">= " if r["seeds_reached"] < r["seeds"] else "") + fmt_metric(r, "periods_to_target")
        table.append([name, f"{r['plateau']:.3g}", f"{r['target']:.3g}", first, mean,
                      f"{r['seeds_reached']} of {r['seeds']}"])
    return markdown_table(head, table)
