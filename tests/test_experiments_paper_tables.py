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
        evals += [{"strategy": "pqa", "density": 0.1, "seed": s, "start_point": 0, "success": True},
                  {"strategy": "ra", "density": 0.1, "seed": s, "start_point": 0, "success": False}]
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
