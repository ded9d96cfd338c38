"""Tests of experiments.learning_speed on hand-made curves with known answers."""

from __future__ import annotations

import math

import pytest

from experiments import learning_speed as ls


def _curve(method, seed, values, every=10):
    return [{"setting": "s", "method": method, "seed": seed, "period": every * i, "value": v}
            for i, v in enumerate(values)]


def test_plateau_and_first_reaching():
    assert ls.plateau([0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0, 0.8, 1.0]) == pytest.approx(0.9)  # last 2 of 10
    assert ls.plateau([0.5]) == 0.5 and math.isnan(ls.plateau([]))
    assert ls.plateau([0.1, 0.2, 0.3]) == 0.3  # at least one point
    assert ls.first_reaching([0, 10, 20], [0.1, 0.8, 0.9], 0.8) == 10
    assert math.isnan(ls.first_reaching([0, 10], [0.1, 0.2], 0.8))


def test_periods_to_target_per_seed_with_censoring():
    curve = []
    for seed in range(5):
        curve += _curve("fast", seed, [0.0, 0.9, 1.0, 1.0, 1.0])       # reaches 0.8 at 10
        curve += _curve("slow", seed, [0.0, 0.2, 0.5, 0.85, 0.9] if seed < 3 else [0.0, 0.1, 0.2, 0.3, 0.4])
    speed, seeds = ls.learning_speed(curve, ["setting"], censor=50)
    by = {r["method"]: r for r in speed}
    assert by["fast"]["best_method"] == "fast" and by["fast"]["target"] == pytest.approx(0.8)
    assert by["fast"]["periods_to_target"] == 10 and by["fast"]["mean_curve_periods"] == 10
    slow = [r for r in seeds if r["method"] == "slow"]
    assert [r["periods_to_target"] for r in slow] == [30, 30, 30, 50, 50] and sum(r["reached"] for r in slow) == 3
    assert by["slow"]["periods_to_target"] == pytest.approx(38) and by["slow"]["seeds_reached"] == 3
    lo, hi = by["slow"]["periods_to_target_lo"], by["slow"]["periods_to_target_hi"]
    assert 0 <= lo < 38 < hi <= 50  # a t-interval over the seeds, clipped to [0, censor]
    assert math.isnan(by["slow"]["mean_curve_periods"])  # the seed mean never reaches 0.8


def test_nothing_learned_is_not_measurable_and_fixed_methods_are_left_out():
    curve = _curve("a", 0, [0.0, 0.0, 0.0]) + _curve("b", 0, [0.0, 0.0, 0.0]) + _curve("apf", 0, [0.9])
    speed, seeds = ls.learning_speed(curve, ["setting"], censor=40)
    assert {r["method"] for r in speed} == {"a", "b"}
    assert all(math.isnan(r["periods_to_target"]) for r in speed) and not any(r["reached"] for r in seeds)
    assert "not measurable" in ls.speed_markdown(speed) and "(best)" not in ls.speed_markdown(speed)
