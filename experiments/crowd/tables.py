"""The crowd study's statistics tables, computed from the raw per-robot and per-team rows.

Order of work (one way): raw rows (``robots``, ``teams``) -> one value per seed and evaluation point
(:func:`eval_curve_seed_table`) -> the greedy curve over seeds (:func:`eval_curve_table`) and the learning
speed (:mod:`experiments.learning_speed`) -> final per-seed metrics at the last evaluation point
(:func:`seed_table`) -> mean and interval over seeds (:func:`results_table`) and paired tests
(:func:`tests_table`); training curves (:func:`train_curves_table`) straight from the raw training rows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from experiments import learning_speed, stats
from experiments.crowd.metrics import CURVE, METRICS, PQA, RA, SETTING, TESTED, base_method, bounds, trains_on_steps
from experiments.episodes import PARTNERS
from experiments.tables import group_by, mean_rows, nanmean

KEYS = ["method", *SETTING]


def _rate(rows: list[Mapping], pred) -> float:
    return float(np.mean([bool(pred(r)) for r in rows])) if rows else math.nan


def episode_metrics(robots: list[Mapping], teams: list[Mapping], max_steps: int) -> dict[str, float]:
    """The metrics of :mod:`experiments.crowd.metrics` over a set of evaluation episodes of one seed
    (``max_steps``: the episodes' step limit, charged to every robot that did not arrive)."""
    arrived = [r for r in robots if r["success"]]
    return {
        "robot_episodes": len(robots),
        "completion": _rate(robots, lambda r: r["success"]),
        "steps_to_goal": nanmean(r["steps"] for r in arrived),
        "steps_charged": nanmean(r["steps"] if r["success"] else max_steps for r in robots),
        **{f"contacts_{p}": float(np.mean([r[f"contacts_{p}"] for r in robots])) for p in PARTNERS},
        "timeout_rate": _rate(robots, lambda r: r["timeout"]),
        "collision_rate": _rate(robots, lambda r: r["outcome"] == "collision"),
        "path_efficiency": nanmean(r["path_efficiency"] for r in arrived),
        "min_separation": nanmean(r["min_separation"] for r in robots),
        "met_rate": _rate(robots, lambda r: r["min_separation"] is not None),
        "team_success": _rate(teams, lambda t: t["team_success"]),
        "makespan": nanmean(t["makespan"] for t in teams),
    }


# where an evaluation point stands: training periods, agent-steps and wall-clock seconds of training before it
EXPERIENCE = ("period", "agent_steps", "train_seconds")


def eval_curve_seed_table(robots: list[Mapping], teams: list[Mapping], max_steps: int,
                          progress: list[Mapping] = ()) -> list[dict[str, Any]]:
    """One row per (method, setting, seed, evaluation point): where training stood (:data:`EXPERIENCE`,
    ``train_seconds`` from the runs' ``progress`` rows) and the metrics over its held-out episodes
    (``max_steps``: the episodes' step limit)."""
    keys = [*KEYS, "seed", "point"]
    team_groups = group_by([t for t in teams if t["phase"] == "eval"], keys)
    seconds = {tuple(p[k] for k in keys): p["train_seconds"] for p in progress}
    return [{**dict(zip(keys, key)), "period": grp[0]["period"], "agent_steps": grp[0]["agent_steps"],
             "train_seconds": seconds.get(key), **episode_metrics(grp, team_groups.get(key, []), max_steps)}
            for key, grp in group_by([r for r in robots if r["phase"] == "eval"], keys).items()]


def eval_curve_table(curve_seeds: list[Mapping]) -> list[dict[str, Any]]:
    """The greedy evaluation curve: per (method, setting, evaluation point), the mean over seeds of where
    training stood (:data:`EXPERIENCE`), and of every curve metric with its interval."""
    keys = [*KEYS, "point"]
    groups = group_by(curve_seeds, keys)
    rows = mean_rows(curve_seeds, keys, CURVE, bounds)
    for row, grp in zip(rows, groups.values()):
        row.update({k: nanmean(g[k] for g in grp) for k in EXPERIENCE})
    return rows


def speed_tables(curve_seeds: list[Mapping], censor: float) -> tuple[list[dict], list[dict]]:
    """:func:`experiments.learning_speed.learning_speed` on the greedy completion curve, in training periods:
    policies trained in agent-steps (evaluated at agent-step points) are compared by the curve instead."""
    curve = [{**{k: r[k] for k in [*KEYS, "seed", "period"]}, "value": r["completion"]} for r in curve_seeds
             if not trains_on_steps(r["method"])]
    return learning_speed.learning_speed(curve, list(SETTING), censor)


def seed_table(curve_seeds: list[Mapping], robots: list[Mapping],
               speed_seeds: list[Mapping] = ()) -> list[dict[str, Any]]:
    """One row per (method, setting, seed): the metrics at its last evaluation point, the completion rate
    during training and the periods to target of the learning speed."""
    keys = [*KEYS, "seed"]
    train = group_by([r for r in robots if r["phase"] == "train"], keys)
    speed = {tuple(r[k] for k in keys): r["periods_to_target"] for r in speed_seeds}
    rows = []
    for key, grp in group_by(curve_seeds, keys).items():
        last = max(grp, key=lambda r: r["point"])
        rows.append({**{k: v for k, v in last.items() if k not in ("period", "point")}, "final_period": last["period"],
                     "train_completion": _rate(train.get(key, []), lambda r: r["success"]),
                     "periods_to_target": speed.get(key, math.nan)})
    return rows


def results_table(seed_rows: list[Mapping]) -> list[dict[str, Any]]:
    """Mean and 95 % t-interval over seeds of every metric per (method, setting)."""
    return mean_rows(seed_rows, KEYS, METRICS, bounds)


def train_curves_table(robots: list[Mapping], window: int) -> list[dict[str, Any]]:
    """Training curves: completion and steps to goal (arrived robots) per window of training periods,
    one value per seed, then mean and interval over seeds."""
    rows = []
    train = [r for r in robots if r["phase"] == "train"]
    for key, grp in group_by(train, KEYS).items():
        per_seed = group_by(grp, ["seed"])
        n_ep = max(r["period"] for r in grp) + 1
        for w0 in range(0, n_ep, window):
            inside = [[r for r in g if w0 <= r["period"] < w0 + window] for g in per_seed.values()]
            comp = stats.mean_ci((_rate(g, lambda r: r["success"]) for g in inside), bounds=(0.0, 1.0))
            steps = stats.mean_ci((nanmean(r["steps"] for r in g if r["success"]) for g in inside),
                                  bounds=(0.0, math.inf))
            rows.append({
                **dict(zip(KEYS, key)),
                "period": w0 + min(window, n_ep - w0) / 2,
                "window": window,
                **{f"completion{s}": v for s, v in zip(("", "_lo", "_hi"), comp[:3])},
                **{f"steps_to_goal{s}": v for s, v in zip(("", "_lo", "_hi"), steps[:3])},
            })
    return rows


def final_robot_steps(robots: list[Mapping]) -> dict[tuple, dict[tuple, float | None]]:
    """Per (method, setting, seed): ``{(episode, robot): steps if it arrived else None}`` at the method's
    last evaluation point. Every method of a setting and seed flies the same held-out tasks, so the keys
    name the same robot-task for every method."""
    evals = [r for r in robots if r["phase"] == "eval"]
    last = {k: max(r["point"] for r in g) for k, g in group_by(evals, [*KEYS, "seed"]).items()}
    out: dict[tuple, dict[tuple, float | None]] = {}
    for r in evals:
        key = tuple(r[k] for k in [*KEYS, "seed"])
        if r["point"] == last[key]:
            out.setdefault(key, {})[(r["episode"], r["robot"])] = float(r["steps"]) if r["success"] else None
    return out


def both_arrived(a: Mapping[tuple, float | None], b: Mapping[tuple, float | None]) -> tuple[float, float, int]:
    """Mean steps of ``a`` and of ``b`` over the robot-tasks both arrived on, and their number (NaN, NaN,
    0 when there are none): steps compared like with like, free of the selection of the conditional
    ``steps_to_goal`` (a method that arrives only on easy tasks has short steps there)."""
    common = [k for k in a if a[k] is not None and b.get(k) is not None]
    if not common:
        return math.nan, math.nan, 0
    return float(np.mean([a[k] for k in common])), float(np.mean([b[k] for k in common])), len(common)


def tests_table(seed_rows: list[Mapping], robots: list[Mapping] = ()) -> list[dict[str, Any]]:
    """Paired tests over the seeds of the table (every seed both methods ran; a seed where a metric is
    undefined for either, e.g. steps when nobody arrived, drops out of that metric's test and the row's
    ``n`` says so), per setting and metric: every method against ``layered:ra`` and, for the others,
    against ``layered:pqa``, and every learner variant (``layered:pqa+two_phase``,
    ``layered:pqa[shield=False]``) against its base method. With the raw ``robots`` rows, the metric
    ``steps_both_arrived`` compares steps over the robot-tasks both methods arrived on (``tasks`` of them
    over all seeds). Holm's correction and the verdicts are applied by :func:`experiments.stats.adjust`,
    over the whole table."""
    methods = list(dict.fromkeys(r["method"] for r in seed_rows))
    refs = [m for m in (RA, PQA) if m in methods]
    steps = final_robot_steps(list(robots)) if robots else {}
    pairs = [(m, ref) for i, ref in enumerate(refs) for m in methods if m not in refs[: i + 1]]
    pairs += [(m, base_method(m)) for m in methods
              if base_method(m) != m and base_method(m) in methods and (m, base_method(m)) not in pairs]
    rows = []
    for setting, grp in group_by(seed_rows, list(SETTING)).items():
        by = {(r["method"], r["seed"]): r for r in grp}
        for m, ref in pairs:
            seeds = sorted({s for (mm, s) in by if mm == m} & {s for (mm, s) in by if mm == ref})
            for metric in TESTED:
                res = stats.compare([by[(m, s)][metric] for s in seeds], [by[(ref, s)][metric] for s in seeds],
                                    paired=True)
                rows.append({**dict(zip(SETTING, setting)), "method": m, "reference": ref, "metric": metric,
                             "seeds": len(seeds), **res})
            if steps:
                both = [both_arrived(steps.get((m, *setting, s), {}), steps.get((ref, *setting, s), {}))
                        for s in seeds]
                res = stats.compare([a for a, _, _ in both], [b for _, b, _ in both], paired=True)
                rows.append({**dict(zip(SETTING, setting)), "method": m, "reference": ref,
                             "metric": "steps_both_arrived", "seeds": len(seeds), **res,
                             "tasks": sum(k for *_, k in both)})
    return rows


def find_test(tests: list[Mapping], setting: tuple, method: str, ref: str, metric: str) -> Mapping:
    """The row of :func:`tests_table` for (setting, method, reference, metric), or ``{}``."""
    for t in tests:
        if (tuple(t[k] for k in SETTING), t["method"], t["reference"], t["metric"]) == (setting, method, ref,
                                                                                        metric):
            return t
    return {}
