"""The crowd study's pre-registered endpoints and their verdicts, on hand-made rows with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.crowd import endpoints, headline


def test_area_under_the_curve_on_a_log_axis():
    flat = [(128, 0.7), (256, 0.7), (8192, 0.7)]
    assert endpoints.auc_log(flat) == pytest.approx(0.7)
    rising = [(128 * 2**k, k / 6) for k in range(7)]  # linear in log2 from 0 to 1
    assert endpoints.auc_log(rising) == pytest.approx(0.5)
    assert endpoints.auc_log([(0, 1.0), *rising]) == pytest.approx(0.5)  # points before 128 are left out
    early = [(128, 0.0), (256, 1.0), (8192, 1.0)]  # learning in the first doubling: almost the whole area
    assert endpoints.auc_log(early) == pytest.approx(1 - 0.5 / 6)
    assert endpoints.auc_log([(512, 0.4)]) == 0.4 and math.isnan(endpoints.auc_log([]))


def test_steps_to_a_fixed_threshold_and_censoring():
    assert endpoints.steps_to([(128, 0.2), (256, 0.61), (512, 0.9)], 0.6, 9999) == (256.0, False)
    assert endpoints.steps_to([(128, 0.2), (256, 0.5)], 0.6, 16384) == (16384.0, True)


def _robot(phase, seed, success, steps, robot=0, point=0, contacts=(0, 0, 0), outcome=None):
    return {"method": "m", "scenario": "random", "density": 0.1, "n_agents": 2, "seed": seed, "phase": phase,
            "point": point, "robot": robot, "success": success, "steps": steps, "outcome": outcome or
            ("goal" if success else "timeout"), "contacts_robot": contacts[0], "contacts_obstacle": contacts[1],
            "contacts_wall": contacts[2]}


def test_endpoint_table_from_curves_and_training_rows():
    curve = [{"method": "m", "scenario": "random", "density": 0.1, "n_agents": 2, "seed": 0, "point": i,
              "agent_steps": t, "completion": c, "contacts_robot": 0.25}
             for i, (t, c) in enumerate([(128, 0.5), (256, 0.75), (512, 1.0)])]
    robots = [_robot("train", 0, True, 100, contacts=(1, 1, 0)), _robot("train", 0, False, 300, robot=1,
                                                                       contacts=(0, 2, 1), outcome="timeout"),
              _robot("train", 0, True, 100, robot=0)]
    row = endpoints.endpoint_table(curve, robots, budget=512)[0]
    assert row["auc"] == pytest.approx(((0.5 + 0.75) / 2 + (0.75 + 1.0) / 2) / 2)
    assert row["final_completion"] == 1.0 and row["steps_to_threshold"] == 256 and not row["censored"]
    assert row["online_completion"] == pytest.approx(2 / 3) and row["online_timeouts"] == pytest.approx(1 / 3)
    assert row["online_robot_contacts"] == pytest.approx(1000 * 1 / 500)
    assert row["online_static_contacts"] == pytest.approx(1000 * 4 / 500)
    assert row["robot_contacts_per_episode"] == pytest.approx(0.5)  # 0.25 per robot x 2 robots
    fixed = endpoints.endpoint_table([{**curve[0], "method": "apf"}], robots, budget=512)
    apf = [r for r in fixed if r["method"] == "apf"][0]
    assert apf["auc"] == apf["final_completion"] == 0.5 and math.isnan(apf["online_completion"])


def _rows(method, setting, values, seeds):
    scen, d, n = setting
    return [{"method": method, "scenario": scen, "density": d, "n_agents": n, "seed": s,
             **{m: float(v[s]) for m, v in values.items()}} for s in range(seeds)]


def test_verdicts_of_the_primary_family():
    """Setting A: PQA's area 0.2 above RA's (better); setting B: equal within noise of 0.01 (equivalent);
    setting C: a noisy difference of 0.05 over 6 seeds (inconclusive); online completion worse in A."""
    rng = np.random.default_rng(0)
    n = 12
    base = {m: rng.uniform(0.4, 0.6, n) for m in endpoints.ENDPOINTS}
    rows = []
    settings = [("random", 0.1, 8), ("random", 0.2, 8), ("doorway", 0.1, 16)]
    for k, setting in enumerate(settings):
        ra = {m: base[m] + 0.01 * rng.normal(size=n) for m in base}
        pqa = {m: ra[m] + 0.01 * rng.normal(size=n) for m in ra}
        if k == 0:
            pqa["auc"] = ra["auc"] + 0.2 + 0.01 * rng.normal(size=n)
            pqa["online_completion"] = ra["online_completion"] - 0.15 + 0.01 * rng.normal(size=n)
        if k == 2:
            pqa["auc"] = ra["auc"] + 0.05 + 0.2 * rng.normal(size=n)
        rows += _rows("layered:pqa", setting, pqa, n if k < 2 else 6) + _rows("layered:ra", setting, ra,
                                                                             n if k < 2 else 6)
    tests = headline.endpoint_tests(rows)
    by = {(t["scenario"], t["density"], t["metric"]): t for t in tests if t["family"] == "primary"}
    assert by[("random", 0.1, "auc")]["decision"] == "higher"
    assert "**PQA better**" in headline.verdict_text(by[("random", 0.1, "auc")])
    assert by[("random", 0.1, "online_completion")]["decision"] == "lower"
    assert "**PQA worse**" in headline.verdict_text(by[("random", 0.1, "online_completion")])
    assert by[("random", 0.2, "auc")]["decision"] == "equivalent"
    assert by[("doorway", 0.1, "auc")]["decision"] == "inconclusive"
    assert {t["family_size"] for t in tests if t["family"] == "primary"} == {6}
    assert all(t["mde"] > 0 for t in tests if t["family"] == "primary")
    text = "\n".join(headline.headline_section(tests, 12, smoke=False))
    assert text.count("**PQA better**") >= 1 and "equivalent within +-0.05" in text and "inconclusive" in text
    smoke = headline.endpoint_tests(rows, smoke=True)
    assert {t["decision"] for t in smoke} == {"smoke run"}


def test_explanatory_contrasts_need_both_arms_and_name_them():
    n = 6
    vals = {m: np.linspace(0.3, 0.5, n) for m in endpoints.ENDPOINTS}
    setting = ("random", 0.1, 8)
    rows = _rows("layered:pqa", setting, {m: v + 0.3 for m, v in vals.items()}, n) + _rows("prior", setting, vals, n)
    tests = [t for t in headline.endpoint_tests(rows) if t["family"] == "explanatory"]
    assert {(t["method"], t["reference"]) for t in tests} == {("layered:pqa", "prior")}
    assert {t["metric"] for t in tests} == set(headline.EXPLAINED)
    # every difference is exactly 0.3 (no spread): the two metrics repeat each other and count once
    assert sum("duplicate_of" in t for t in tests) == 1
    lines = headline.explain_section(tests)
    assert any("learning: PQA against its untrained prior" in ln and "0.3 to 0.3" in ln for ln in lines)


def test_a_masked_arm_is_contrasted_with_its_bare_policy_and_with_the_learner():
    assert headline.mask_contrasts({"apf", "apf+shield", "layered:pqa", "random+shield"}) == [
        ("apf+shield", "apf", "the shield: apf behind it against apf bare"),
        ("layered:pqa", "apf+shield", "the learner against apf, both behind the shield"),
        ("layered:pqa", "random+shield", "the learner against random, both behind the shield")]
    rng = np.random.default_rng(1)
    n, setting = 10, ("random", 0.2, 8)
    bare = {m: rng.uniform(0.5, 0.6, n) for m in endpoints.ENDPOINTS}
    shielded = {m: v + 0.2 + 0.01 * rng.normal(size=n) for m, v in bare.items()}
    rows = _rows("apf", setting, bare, n) + _rows("apf+shield", setting, shielded, n)
    tests = [t for t in headline.endpoint_tests(rows) if t["family"] == "explanatory"]
    assert {(t["method"], t["reference"]) for t in tests} == {("apf+shield", "apf")}
    assert {t["decision"] for t in tests} == {"higher"}
