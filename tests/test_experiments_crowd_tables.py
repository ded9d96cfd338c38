"""Tests of experiments.crowd.tables on hand-made rows with known answers."""

from __future__ import annotations

import math

import pytest

from experiments import stats
from experiments.crowd import tables

SETTING = {"scenario": "random", "density": 0.1, "n_agents": 2}
POINT = {0: 0, 4: 1}  # evaluation point of each evaluated period
MAX_STEPS = 50  # the episodes' step limit (a robot that did not arrive flew 40 steps)


def _robot(method, seed, phase, period, success, **kw):
    at = {"point": POINT[period], "agent_steps": 100 * period} if phase == "eval" else {}
    row = {"method": method, **SETTING, "seed": seed, "phase": phase, "period": period, **at, "episode": 0,
           "success": success, "outcome": "goal" if success else "timeout", "steps": 10 if success else 40,
           "contacts_obstacle": 0, "contacts_wall": 0, "contacts_robot": 0, "timeout": not success,
           "path_efficiency": 0.8 if success else None, "min_separation": None}
    return {**row, **kw}


def _team(method, seed, period, ok):
    return {"method": method, **SETTING, "seed": seed, "phase": "eval", "period": period, "point": POINT[period],
            "agent_steps": 100 * period, "episode": 0,
            "team_success": ok, "makespan": 12.0 if ok else math.nan}


def _rows(n_seeds=5):
    """Evaluations at periods 0 and 4. PQA: nobody arrives at 0, both robots at 4; RA: one of two robots
    arrives at both, and RA's robot 0 meets the other robot. One training period at 0."""
    robots, teams = [], []
    for s in range(n_seeds):
        for m, by_period in (("layered:pqa", {0: (False, False), 4: (True, True)}),
                             ("layered:ra", {0: (True, False), 4: (True, False)})):
            for period, succ in by_period.items():
                for i, ok in enumerate(succ):
                    met = 3.0 if (m, i) == ("layered:ra", 0) else None
                    robots.append(_robot(m, s, "eval", period, ok, min_separation=met, robot=i))
                teams.append(_team(m, s, period, all(succ)))
            robots += [_robot(m, s, "train", 0, True, robot=0), _robot(m, s, "train", 0, False, robot=1)]
    return robots, teams


def _tables(n_seeds=5):
    robots, teams = _rows(n_seeds)
    curve_seeds = tables.eval_curve_seed_table(robots, teams, MAX_STEPS)
    speed, speed_seeds = tables.speed_tables(curve_seeds, censor=8)
    return robots, curve_seeds, speed, tables.seed_table(curve_seeds, robots, speed_seeds)


def test_eval_curve_per_seed_and_over_seeds():
    _, curve_seeds, _, _ = _tables()
    assert len(curve_seeds) == 2 * 5 * 2
    curve = {(r["method"], r["period"]): r for r in tables.eval_curve_table(curve_seeds)}
    assert curve[("layered:pqa", 4)]["point"] == 1 and curve[("layered:pqa", 4)]["agent_steps"] == 400.0
    assert curve[("layered:pqa", 0)]["completion"] == 0.0 and curve[("layered:pqa", 4)]["completion"] == 1.0
    assert curve[("layered:pqa", 0)]["timeout_rate"] == 1.0 and curve[("layered:ra", 4)]["met_rate"] == 0.5
    assert curve[("layered:ra", 4)]["steps_to_goal"] == 10.0 and curve[("layered:ra", 4)]["seeds"] == 5


def test_learning_speed_from_the_greedy_curve():
    _, _, speed, _ = _tables()
    by = {r["method"]: r for r in speed}
    assert by["layered:pqa"]["plateau"] == 1.0 and by["layered:ra"]["plateau"] == 0.5
    assert by["layered:ra"]["best_method"] == "layered:pqa" and by["layered:ra"]["target"] == pytest.approx(0.8)
    assert by["layered:pqa"]["periods_to_target"] == 4.0 and by["layered:pqa"]["seeds_reached"] == 5
    assert by["layered:ra"]["seeds_reached"] == 0 and by["layered:ra"]["periods_to_target"] == 8.0  # censored
    assert math.isnan(by["layered:ra"]["mean_curve_periods"])


def test_seed_table_takes_the_last_evaluation():
    _, _, _, seeds = _tables()
    pqa = [r for r in seeds if r["method"] == "layered:pqa"]
    ra = [r for r in seeds if r["method"] == "layered:ra"]
    assert len(pqa) == len(ra) == 5 and {r["final_period"] for r in seeds} == {4}
    assert {r["completion"] for r in pqa} == {1.0} and {r["completion"] for r in ra} == {0.5}
    assert {r["steps_to_goal"] for r in ra} == {10.0}  # arrived robots only
    assert {r["steps_charged"] for r in ra} == {30.0} and {r["steps_charged"] for r in pqa} == {10.0}  # (10 + 50) / 2
    assert {r["met_rate"] for r in ra} == {0.5} and {r["min_separation"] for r in ra} == {3.0}
    assert {r["team_success"] for r in ra} == {0.0} and {r["train_completion"] for r in pqa} == {0.5}
    assert {r["periods_to_target"] for r in ra} == {8.0} and all(math.isnan(r["makespan"]) for r in ra)


def test_results_and_tests_agree_with_the_seed_table():
    _, _, _, seeds = _tables()
    results = {r["method"]: r for r in tables.results_table(seeds)}
    assert results["layered:ra"]["completion"] == 0.5 and results["layered:ra"]["seeds"] == 5
    for r in results.values():
        for m in ("completion", "timeout_rate", "team_success"):
            if math.isfinite(r[f"{m}_lo"]):
                assert 0.0 <= r[f"{m}_lo"] <= r[m] <= r[f"{m}_hi"] <= 1.0
    tests = stats.adjust(tables.tests_table(seeds), family="test")
    t = tables.find_test(tests, ("random", 0.1, 2), "layered:pqa", "layered:ra", "completion")
    assert t["n"] == 5 and t["diff"] == pytest.approx(0.5)
    # identical differences: no t-test; the exact Wilcoxon test of 5 positive pairs gives p = 2 / 2**5
    assert math.isnan(t["paired_p"]) and t["test"] == "Wilcoxon signed-rank" and t["p"] == pytest.approx(0.0625)
    assert t["verdict"].startswith("no detectable difference") and t["p_holm"] >= t["p"]
    speed = tables.find_test(tests, ("random", 0.1, 2), "layered:pqa", "layered:ra", "periods_to_target")
    assert speed["diff"] == pytest.approx(-4.0)


def test_train_curves_windows():
    robots, *_ = _tables(2)
    rows = tables.train_curves_table(robots, window=1)
    assert {r["period"] for r in rows} == {0.5} and {r["window"] for r in rows} == {1}
    assert {r["completion"] for r in rows} == {0.5}


def test_steps_on_the_robot_tasks_both_methods_arrived_on():
    a = {(0, 0): 10.0, (0, 1): 30.0, (1, 0): None}
    b = {(0, 0): 14.0, (0, 1): None, (1, 0): 20.0}
    assert tables.both_arrived(a, b) == (10.0, 14.0, 1)  # only robot 0 of episode 0 arrived in both
    assert tables.both_arrived(a, {}) [2] == 0 and math.isnan(tables.both_arrived(a, {})[0])
    robots, _, _, seeds = _tables()
    tests = tables.tests_table(seeds, robots)
    t = tables.find_test(tests, ("random", 0.1, 2), "layered:pqa", "layered:ra", "steps_both_arrived")
    # at the last evaluation both methods' robot 0 arrived in 10 steps on every seed: 5 robot-tasks, no difference
    assert t["tasks"] == 5 and t["n"] == 5 and t["diff"] == 0.0


def test_tests_use_the_seed_set_of_the_table_and_say_where_a_metric_is_undefined():
    _, _, _, seeds = _tables()
    for r in seeds:
        if r["method"] == "layered:ra" and r["seed"] < 2:
            r["steps_to_goal"] = math.nan  # nobody arrived on those seeds
    results = {r["method"]: r for r in tables.results_table(seeds)}
    assert results["layered:ra"]["steps_to_goal_n"] == 3 and results["layered:ra"]["seeds"] == 5
    t = tables.find_test(tables.tests_table(seeds), ("random", 0.1, 2), "layered:pqa", "layered:ra", "steps_to_goal")
    assert t["n"] == 3 and t["seeds"] == 5
