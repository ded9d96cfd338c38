"""The paper reproduction's statistics tables, computed from the raw per-period rows (one way): the greedy
evaluation curve per seed (:func:`eval_curve_seed_table`) and over seeds (:func:`eval_curve_table`), the
learning speed (:func:`speed_tables`), per-unit metrics (:func:`unit_table`), mean and interval over seeds
(:func:`results_table`), paired tests (:func:`tests_table`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from experiments import learning_speed, stats
from experiments.paper.metrics import CURVE, METRICS, PAIRS, bounds
from experiments.tables import group_by, mean_rows, nanmean


def _first_completions(periods: list[Mapping]) -> tuple[list[float], int]:
    firsts, censored = [], 0
    for _, rows in group_by(periods, ["seed", "start_point"]).items():
        rows = sorted(rows, key=lambda r: r["period"])
        hit = [r for r in rows if r["success"]]
        if hit:
            firsts.append(hit[0]["cum_steps"] - hit[0]["steps"])
        else:
            firsts.append(rows[-1]["cum_steps"])
            censored += 1
    return firsts, censored


def _final_success(evals: list[Mapping]) -> float:
    if not evals:
        return math.nan
    last = max(r["period"] for r in evals)
    return float(np.mean([bool(r["success"]) for r in evals if r["period"] == last]))


def eval_curve_seed_table(evals: list[Mapping]) -> list[dict[str, Any]]:
    """One row per (strategy, density, seed, evaluation point) over the held-out periods of its start points."""
    keys = ["strategy", "density", "seed", "period"]
    rows = []
    for key, grp in group_by(evals, keys).items():
        outcomes = [r["outcome"] for r in grp]
        rows.append({**dict(zip(keys, key)), "eval_periods": len(grp),
                     "success": float(np.mean([bool(r["success"]) for r in grp])),
                     "steps_completed": nanmean(r["steps"] for r in grp if r["success"]),
                     "timeout": outcomes.count("timeout") / len(grp),
                     "collision": outcomes.count("collision") / len(grp)})
    return rows


def eval_curve_table(curve_seeds: list[Mapping]) -> list[dict[str, Any]]:
    """The greedy evaluation curve: per (strategy, density, evaluation point), mean and interval over seeds."""
    return mean_rows(curve_seeds, ["strategy", "density", "period"], CURVE, bounds)


def speed_tables(curve_seeds: list[Mapping], censor: float) -> tuple[list[dict], list[dict]]:
    """:func:`experiments.learning_speed.learning_speed` on the greedy success curve, per density."""
    curve = [{"density": r["density"], "method": r["strategy"], "seed": r["seed"], "period": r["period"],
              "value": r["success"]} for r in curve_seeds]
    speed, seeds = learning_speed.learning_speed(curve, ["density"], censor)
    for r in speed + seeds:
        r["strategy"] = r.pop("method")
    return speed, seeds


def _unit_metrics(periods: list[Mapping], evals: list[Mapping], tasks: int) -> dict[str, float]:
    steps = np.array([r["steps"] for r in periods], float)
    succ = np.array([bool(r["success"]) for r in periods])
    n_succ = int(succ.sum())
    firsts, censored = _first_completions(periods)
    outcomes = [r["outcome"] for r in periods]
    final = np.array([bool(r["at_final"]) for r in periods])
    return {
        "tasks": tasks,
        "periods": len(periods),
        "completion_pct": 100.0 * float(succ.mean()) if len(succ) else math.nan,
        "collision_pct": 100.0 * outcomes.count("collision") / max(len(outcomes), 1),
        "timeout_pct": 100.0 * outcomes.count("timeout") / max(len(outcomes), 1),
        "steps_completed": float(steps[succ].mean()) if n_succ else math.nan,
        "distance_completed": nanmean(r["start_goal_distance"] for r in periods if r["success"]),
        "steps_per_completion": float(steps.sum() / n_succ) if n_succ else math.nan,
        "efficiency_completed": nanmean(r["path_efficiency"] for r in periods if r["success"]),
        "completion_final_pct": 100.0 * float(succ[final].mean()) if final.any() else math.nan,
        "steps_completed_final": float(steps[succ & final].mean()) if (succ & final).any() else math.nan,
        "first_completion_steps": float(np.mean(firsts)) if firsts else math.nan,
        "never_completed_tasks": censored,
        "eval_success": _final_success(evals),
        "train_steps": float(steps.sum()),
    }


def unit_table(periods: list[Mapping], evals: list[Mapping], unit: Sequence[str],
               speed_seeds: Sequence[Mapping] = ()) -> list[dict[str, Any]]:
    """One row of metrics per (strategy, density, *unit) group; ``speed_seeds`` (per-seed learning speed)
    fills ``periods_to_target`` where the unit is the seed (NaN otherwise)."""
    keys = ["strategy", "density", *unit]
    ev = group_by(evals, keys)
    speed = {(r["strategy"], r["density"], r["seed"]): r["periods_to_target"] for r in speed_seeds}
    rows = []
    for key, grp in group_by(periods, keys).items():
        n_tasks = len({(r["seed"], r["start_point"]) for r in grp})
        row = {**dict(zip(keys, key)), **_unit_metrics(grp, ev.get(key, []), n_tasks)}
        row["periods_to_target"] = speed.get(key, math.nan) if list(unit) == ["seed"] else math.nan
        rows.append(row)
    return rows


def results_table(units: list[Mapping]) -> list[dict[str, Any]]:
    """Mean and 95 % t-interval (clipped to the metric's range) over seeds of every metric, per (strategy, density)."""
    keys = ["strategy", "density"]
    rows = mean_rows(units, keys, METRICS, bounds)
    for row, grp in zip(rows, group_by(units, keys).values()):
        for m in ("collision_pct", "timeout_pct", "distance_completed", "efficiency_completed"):
            row[m] = nanmean(g[m] for g in grp)
        row["never_completed_tasks"] = int(sum(g["never_completed_tasks"] for g in grp))
    return rows


def _paired(units: list[Mapping], unit: Sequence[str], a: str, b: str, density: float,
            metric: str) -> dict[str, float]:
    by = {(r["strategy"], *[r[u] for u in unit]): r.get(metric, math.nan) for r in units if r["density"] == density}
    common = sorted({k[1:] for k in by if k[0] == a} & {k[1:] for k in by if k[0] == b})
    return stats.compare([by[(a, *k)] for k in common], [by[(b, *k)] for k in common], paired=True)


def both_completed(periods: list[Mapping], a: str, b: str, density: float,
                   unit: Sequence[str]) -> dict[tuple, tuple[float, float, int]]:
    """Per unit: the mean steps of ``a`` and of ``b`` over the training periods both completed, and their
    number. Period ``p`` of a start point has the same map, goal and start for every strategy (the seeds
    never depend on it), so this compares equally long tasks, free of the selection of the conditional
    ``steps_completed`` (a strategy that completes only the short, early periods has short completions)."""
    done: dict[tuple, float | None] = {}
    groups: dict[tuple, list[tuple[float, float]]] = {}
    for r in periods:
        if r["density"] == density and r["strategy"] in (a, b):
            done[(r["strategy"], r["seed"], r["start_point"], r["period"])] = (
                float(r["steps"]) if r["success"] else None)
            groups.setdefault(tuple(r[u] for u in unit), [])
    for r in periods:
        if r["density"] == density and r["strategy"] == a:
            x, y = (done.get((s, r["seed"], r["start_point"], r["period"])) for s in (a, b))
            if x is not None and y is not None:
                groups[tuple(r[u] for u in unit)].append((x, y))
    return {k: (float(np.mean([x for x, _ in v])), float(np.mean([y for _, y in v])), len(v)) if v else
            (math.nan, math.nan, 0) for k, v in sorted(groups.items())}


def tests_table(seed_units: list[Mapping], task_units: list[Mapping], strategies: Sequence[str],
                densities: Sequence[float], periods: Sequence[Mapping] = ()) -> list[dict[str, Any]]:
    """PQA vs RA (and the ablation pairs) per density and metric, paired over seeds and over tasks; every
    other arm against its strategy's default arm and PQA against RA inside each arm; with
    the raw ``periods``, ``steps_both_completed`` (:func:`both_completed`, ``periods`` of them per row);
    and, per strategy, the dense world against the sparse one (unpaired, maps differ). Holm's correction
    and the verdicts are applied by :func:`experiments.stats.adjust`, one family per unit."""
    from experiments.paper.spec import base_arm

    pairs = [(a, b) for a, b in PAIRS if a in strategies and b in strategies]
    arms = [s for s in strategies if base_arm(s) != s]
    pairs += [(s, base_arm(s)) for s in arms if base_arm(s) in strategies]
    pairs += [(s, s.replace("pqa", "ra", 1)) for s in arms
              if base_arm(s) == "pqa" and s.replace("pqa", "ra", 1) in strategies]
    rows = []
    views = (("seed", seed_units, ["seed"]), ("task", task_units, ["seed", "start_point"]))
    for a, b in pairs:
        for d in densities:
            for m in METRICS:
                for unit_name, units, unit in views:
                    if unit_name == "task" and m == "periods_to_target":
                        continue  # the learning speed is measured per seed only
                    res = _paired(units, unit, a, b, d, m)
                    rows.append({"comparison": f"{a} vs {b}", "density": d, "metric": m, "unit": unit_name, **res})
            if periods:
                for unit_name, _, unit in views:
                    matched = both_completed(list(periods), a, b, d, unit)
                    res = stats.compare([v[0] for v in matched.values()], [v[1] for v in matched.values()],
                                        paired=True)
                    rows.append({"comparison": f"{a} vs {b}", "density": d, "metric": "steps_both_completed",
                                 "unit": unit_name, **res, "periods": sum(v[2] for v in matched.values())})
    if len(densities) >= 2:
        lo_d, hi_d = min(densities), max(densities)
        for s in strategies:
            for m in ("steps_completed", "steps_per_completion", "completion_pct"):
                hi = [r[m] for r in seed_units if r["strategy"] == s and r["density"] == hi_d]
                lo = [r[m] for r in seed_units if r["strategy"] == s and r["density"] == lo_d]
                res = stats.compare(hi, lo)
                rows.append({"comparison": density_comparison(s, hi_d, lo_d), "density": hi_d, "metric": m,
                             "unit": "seed", **res})
    return rows


CLAIM_METRICS = ("steps_completed", "steps_completed_final", "steps_both_completed", "steps_per_completion",
                 "completion_pct", "completion_final_pct", "eval_success", "periods_to_target")


def is_claim(test: Mapping[str, Any]) -> bool:
    """A test of one of the paper's claims: PQA against RA in the default arm on a claimed metric."""
    return test["comparison"] == "pqa vs ra" and test["metric"] in CLAIM_METRICS


def adjust(tests: list[dict[str, Any]], smoke: bool) -> list[dict[str, Any]]:
    """Holm's correction, then the decisions, over four families: the paper's claims (PQA against RA in the
    default arm, :func:`is_claim`) and every other test, each in the seed view (which carries the verdicts)
    and in the per-task view beside it."""
    for unit in ("seed", "task"):
        for claims, name in ((True, "the paper's claims"), (False, "arms and ablations")):
            stats.adjust([t for t in tests if t["unit"] == unit and is_claim(t) == claims],
                         family=f"{name}, {unit} unit", smoke=smoke)
    return tests


def density_comparison(strategy: str, hi_d: float, lo_d: float) -> str:
    """The ``comparison`` name of a dense-against-sparse test."""
    return f"{strategy}: density {hi_d:g} vs {lo_d:g}"


def find_test(tests: list[Mapping], comparison: str, density: float, metric: str, unit: str = "seed") -> Mapping:
    """The row of :func:`tests_table` for (comparison, density, metric, unit), or ``{}``."""
    for t in tests:
        if (t["comparison"], t["density"], t["metric"], t["unit"]) == (comparison, density, metric, unit):
            return t
    return {}
