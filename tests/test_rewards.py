"""Reward terms on hand-built states: the paper's eq. (1) and the dynamic, goal and task terms."""

import numpy as np
import pytest

from swarmpqa.config import SwarmConfig
from swarmpqa.layout import HIT_NOTHING, HIT_OBSTACLE, HIT_ROBOT, HIT_WALL
from swarmpqa.rewards import RewardTerms, StepOutcome, eq1

CFG = SwarmConfig()  # d_min 2, d_max 30, 7 rays, 4 neighbours
R = 7


def outcome(ranges, kinds, gaps=None, hit_static=False, hit_robot=False, arrived=False, before=100.0, after=95.0):
    ranges = np.atleast_2d(np.asarray(ranges, float))
    kinds = np.atleast_2d(np.asarray(kinds, np.int64))
    m = len(ranges)
    gaps = np.full((m, 4), np.inf) if gaps is None else np.atleast_2d(np.asarray(gaps, float))
    return StepOutcome(ranges, kinds, gaps, np.full(m, hit_static), np.full(m, hit_robot), np.full(m, arrived),
                       np.full(m, before), np.full(m, after))


def terms(out):
    rt = RewardTerms(CFG)
    return dict(zip(rt.names, rt(out)[0]))


def test_eq1_three_cases():
    k = CFG.sensors.d_min / R
    assert eq1([[80.0] * R], 2.0, 30.0, k)[0] == 0.0  # open area
    assert eq1([[1.5] + [80.0] * 6], 2.0, 30.0, k)[0] == -1.0  # at or below d_min: collision
    assert eq1([[2.0] + [80.0] * 6], 2.0, 30.0, k)[0] == -1.0
    got = eq1([[10.0, 20.0] + [80.0] * 5], 2.0, 30.0, k)[0]
    assert got == pytest.approx(-k * (1 / 10 + 1 / 20))
    worst = eq1([[2.0001] * R], 2.0, 30.0, k)[0]
    assert -1.0 <= worst < -0.99  # k keeps the value in [-1, 0]


def test_static_term_is_eq1_on_wall_and_obstacle_readings_only():
    ranges = [10.0, 20.0, 5.0, 80.0, 80.0, 80.0, 80.0]
    kinds = [HIT_WALL, HIT_OBSTACLE, HIT_ROBOT] + [HIT_NOTHING] * 4
    t = terms(outcome(ranges, kinds))
    k = CFG.sensors.d_min / R
    assert t["static"] == pytest.approx(-k * (1 / 10 + 1 / 20))
    k_dyn = CFG.sensors.d_min / (R + 4)
    assert t["dynamic"] == pytest.approx(-k_dyn * (1 / 5))


def test_contact_gives_minus_one():
    far = [80.0] * R
    nothing = [HIT_NOTHING] * R
    assert terms(outcome(far, nothing, hit_static=True))["static"] == -1.0
    assert terms(outcome(far, nothing, hit_static=True))["task"] == CFG.rewards.collision
    t = terms(outcome(far, nothing, hit_robot=True))
    assert t["dynamic"] == -1.0 and t["task"] == CFG.rewards.collision and t["static"] == 0.0


def test_neighbour_gaps_feed_the_dynamic_term():
    far, nothing = [80.0] * R, [HIT_NOTHING] * R
    k_dyn = CFG.sensors.d_min / (R + 4)
    t = terms(outcome(far, nothing, gaps=[[8.0, 25.0, np.inf, np.inf]]))
    assert t["dynamic"] == pytest.approx(-k_dyn * (1 / 8 + 1 / 25))
    assert terms(outcome(far, nothing, gaps=[[1.0, np.inf, np.inf, np.inf]]))["dynamic"] == -1.0


def test_goal_and_task_terms():
    far, nothing = [80.0] * R, [HIT_NOTHING] * R
    step = CFG.robot.step_length
    t = terms(outcome(far, nothing, before=100.0, after=100.0 - 0.5 * step))
    assert t["goal"] == pytest.approx(0.5) and t["task"] == CFG.rewards.step_cost
    assert terms(outcome(far, nothing, before=100.0, after=100.0 + 3 * step))["goal"] == -1.0
    t = terms(outcome(far, nothing, arrived=True))
    assert t["goal"] == CFG.rewards.arrival and t["task"] == CFG.rewards.arrival


def test_kernel_matches_reference_on_random_states():
    rng = np.random.default_rng(0)
    m = 200
    ranges = rng.uniform(0, 80, (m, R))
    kinds = rng.integers(0, 4, (m, R))
    gaps = np.where(rng.random((m, 4)) < 0.5, rng.uniform(0, 80, (m, 4)), np.inf)
    out = StepOutcome(ranges, kinds, gaps, np.zeros(m, bool), np.zeros(m, bool), np.zeros(m, bool),
                      np.full(m, 50.0), np.full(m, 48.0))
    res = RewardTerms(CFG)(out)
    s = CFG.sensors
    static_d = np.where((kinds == HIT_WALL) | (kinds == HIT_OBSTACLE), ranges, np.inf)
    np.testing.assert_allclose(res[:, 0], eq1(static_d, s.d_min, s.d_max, s.d_min / R))
    robot_d = np.concatenate([np.where(kinds == HIT_ROBOT, ranges, np.inf), gaps], axis=1)
    np.testing.assert_allclose(res[:, 1], eq1(robot_d, s.d_min, s.d_max, s.d_min / (R + 4)))
    assert (res[:, :2] >= -1).all() and (res[:, :2] <= 0).all()


def test_scalar_is_the_weighted_sum():
    rt = RewardTerms(SwarmConfig.from_dict({"rewards": {"weights": {"static": 2.0, "task": 1.0}}}))
    t = np.array([[-0.5, -0.2, 0.3, 1.0]])
    assert rt.scalar(t)[0] == pytest.approx(2.0 * -0.5 + 1.0)
