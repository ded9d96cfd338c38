"""Tests of experiments.paper.tables on hand-made periods with known answers."""

from __future__ import annotations

import math

import pytest

from experiments.paper import tables


def _period(strategy, seed, point, period, success, steps, cum, final=True):
    return {"strategy": strategy, "density": 0.1, "seed": seed, "start_point": point, "period": period,
            "success": success, "steps": steps, "cum_steps": cum, "outcome": "goal" if success else "collision",
            "start_goal_distance": 100.0, "path_efficiency": 0.9 if success else None, "at_final": final}


def _rows(n_seeds=5):
    periods, evals = [], []
    for s in range(n_seeds):
        # pqa: fails once, then completes in 50 steps; ra: never completes
        periods += [_period("pqa", s, 0, 0, False, 30, 30), _period("pqa", s, 0, 1, True, 50, 80)]
        periods += [_period("ra", s, 0, 0, False, 20, 20), _period("ra", s, 0, 1, False, 20, 40)]
        for period, ok in ((0, False), (2, True)):  # pqa learns by period 2, ra never
            evals += [{"strategy": "pqa", "density": 0.1, "seed": s, "start_point": 0, "period": period, "episode": 0,
                       "success": ok, "steps": 30, "outcome": "goal" if ok else "timeout"},
                      {"strategy": "ra", "density": 0.1, "seed": s, "start_point": 0, "period": period, "episode": 0,
                       "success": False, "steps": 60, "outcome": "collision"}]
    return periods, evals


def test_unit_metrics():
    units = {r["strategy"]: r for r in tables.unit_table(*_rows(1), ["seed"])}
    pqa, ra = units["pqa"], units["ra"]
    assert pqa["completion_pct"] == 50.0 and pqa["steps_completed"] == 50.0 and pqa["steps_per_completion"] == 80.0
    assert pqa["first_completion_steps"] == 30.0 and pqa["eval_success"] == 1.0
    assert ra["completion_pct"] == 0.0 and math.isnan(ra["steps_completed"]) and ra["never_completed_tasks"] == 1
    assert ra["first_completion_steps"] == 40.0  # censored at the total


def test_results_and_tests():
    periods, evals = _rows()
    seeds = tables.unit_table(periods, evals, ["seed"])
    results = {r["strategy"]: r for r in tables.results_table(seeds)}
    assert results["pqa"]["completion_pct"] == 50.0 and results["pqa"]["seeds"] == 5
    tests = tables.tests_table(seeds, tables.unit_table(periods, evals, ["seed", "start_point"]), ["pqa", "ra"],
                               [0.1])
    t = tables.find_test(tests, "pqa vs ra", 0.1, "completion_pct")
    assert t["n"] == 5 and t["diff"] == pytest.approx(50.0)
    assert math.isnan(tables.find_test(tests, "pqa vs ra", 0.1, "steps_completed")["diff"])  # RA never completed


def test_eval_curve_and_learning_speed():
    _, evals = _rows()
    curve_seeds = tables.eval_curve_seed_table(evals)
    curve = {(r["strategy"], r["period"]): r for r in tables.eval_curve_table(curve_seeds)}
    assert curve[("pqa", 0)]["success"] == 0.0 and curve[("pqa", 2)]["success"] == 1.0
    assert curve[("pqa", 2)]["steps_completed"] == 30.0 and curve[("ra", 2)]["collision"] == 1.0
    assert curve[("pqa", 0)]["timeout"] == 1.0 and curve[("pqa", 2)]["seeds"] == 5
    speed, seeds = tables.speed_tables(curve_seeds, censor=4)
    by = {r["strategy"]: r for r in speed}
    assert by["pqa"]["best_method"] == "pqa" and by["pqa"]["target"] == pytest.approx(0.8)
    assert by["pqa"]["periods_to_target"] == 2.0 and by["ra"]["seeds_reached"] == 0
    assert by["ra"]["periods_to_target"] == 4.0  # censored at the budget plus one interval
    units = tables.unit_table(*_rows(), ["seed"], seeds)
    assert {r["periods_to_target"] for r in units if r["strategy"] == "pqa"} == {2.0}
    assert {r["eval_success"] for r in units if r["strategy"] == "pqa"} == {1.0}  # the last evaluation only
