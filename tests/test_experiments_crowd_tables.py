"""Tests of experiments.crowd.tables on hand-made rows with known answers."""

from __future__ import annotations

import math

import pytest

from experiments.crowd import tables

SETTING = {"scenario": "random", "density": 0.1, "n_agents": 2}


def _robot(method, seed, phase, episode, success, **kw):
    row = {"method": method, **SETTING, "seed": seed, "phase": phase, "episode": episode, "success": success,
           "steps": 10 if success else 40, "contacts_obstacle": 0, "contacts_wall": 0, "contacts_robot": 0,
           "timeout": not success, "path_efficiency": 0.8 if success else None, "min_separation": None}
    return {**row, **kw}


def _team(method, seed, phase, episode, ok):
    return {"method": method, **SETTING, "seed": seed, "phase": phase, "episode": episode, "team_success": ok,
            "makespan": 12.0 if ok else math.nan}


def _rows(n_seeds=5):
    """PQA: both robots arrive at every seed; RA: one of two robots arrives; robot 0 of RA meets robot 1."""
    robots, teams = [], []
    for s in range(n_seeds):
        for m, succ in (("layered:pqa", (True, True)), ("layered:ra", (True, False))):
            for i, ok in enumerate(succ):
                robots.append(_robot(m, s, "eval", 0, ok, min_separation=3.0 if (m, i) == ("layered:ra", 0) else None))
                robots.append(_robot(m, s, "train", 0, ok and i == 0))
            teams.append(_team(m, s, "eval", 0, all(succ)))
    return robots, teams


def test_seed_table_reduces_each_seed():
    seeds = tables.seed_table(*_rows())
    pqa = [r for r in seeds if r["method"] == "layered:pqa"]
    ra = [r for r in seeds if r["method"] == "layered:ra"]
    assert len(pqa) == len(ra) == 5
    assert {r["completion"] for r in pqa} == {1.0} and {r["completion"] for r in ra} == {0.5}
    assert {r["steps_to_goal"] for r in ra} == {10.0}  # arrived robots only
    assert {r["met_rate"] for r in ra} == {0.5} and {r["min_separation"] for r in ra} == {3.0}
    assert {r["team_success"] for r in ra} == {0.0} and {r["train_completion"] for r in pqa} == {0.5}
    assert all(math.isnan(r["makespan"]) for r in ra)


def test_results_and_tests_agree_with_the_seed_table():
    seeds = tables.seed_table(*_rows())
    results = {r["method"]: r for r in tables.results_table(seeds)}
    assert results["layered:ra"]["completion"] == 0.5 and results["layered:ra"]["seeds"] == 5
    for r in results.values():
        for m in ("completion", "timeout_rate", "team_success"):
            if math.isfinite(r[f"{m}_lo"]):
                assert 0.0 <= r[f"{m}_lo"] <= r[m] <= r[f"{m}_hi"] <= 1.0
    t = tables.find_test(tables.tests_table(seeds), ("random", 0.1, 2), "layered:pqa", "layered:ra", "completion")
    assert t["n"] == 5 and t["diff"] == pytest.approx(0.5)
    # identical differences: no t-test; the exact Wilcoxon test of 5 positive pairs gives p = 2 / 2**5
    assert math.isnan(t["paired_p"]) and t["test"] == "Wilcoxon signed-rank" and t["p"] == pytest.approx(0.0625)
    assert t["verdict"].startswith("no detectable difference")


def test_train_curves_windows():
    robots, _ = _rows(2)
    rows = tables.train_curves_table(robots, window=1)
    assert {r["period"] for r in rows} == {0.5} and {r["window"] for r in rows} == {1}
    assert {r["completion"] for r in rows} == {0.5}
