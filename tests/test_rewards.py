"""Reward terms on hand-built states: the paper's eq. (1) and the dynamic, goal and task terms."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpqa.codes import HIT_NOTHING, HIT_OBSTACLE, HIT_ROBOT, HIT_WALL
from swarmpqa.config import SwarmConfig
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


def _random_outcome(rng, m, r):
    """``m`` random robots' step outcomes with ``r`` rays: readings, hit kinds, half the neighbour gaps in
    range, nobody colliding or arriving, each 2 units nearer its goal."""
    ranges = rng.uniform(0, 80, (m, r))
    kinds = rng.integers(0, 4, (m, r))
    gaps = np.where(rng.random((m, 4)) < 0.5, rng.uniform(0, 80, (m, 4)), np.inf)
    return StepOutcome(ranges, kinds, gaps, np.zeros(m, bool), np.zeros(m, bool), np.zeros(m, bool),
                       np.full(m, 50.0), np.full(m, 48.0))


def test_kernel_matches_reference_on_random_states():
    rng = np.random.default_rng(0)
    m = 200
    out = _random_outcome(rng, m, R)
    ranges, kinds, gaps = out.ranges, out.kinds, out.nb_gap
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


# ---------------------------------------------------------------------------- eq. (1) over the front readings
PAPER = SwarmConfig.from_dict({"sensors": {"layout": "paper"}})  # rays -150, -90, -45, 0, 45, 90, 150
FRONT = PAPER.sensors.front_rays  # (1, 2, 3, 4, 5)


def paper_terms(out):
    rt = RewardTerms(PAPER)
    return dict(zip(rt.names, rt(out)[0]))


def test_eq1_over_the_front_readings_ignores_the_rear_rays():
    k = PAPER.sensors.d_min / 5  # n_front = 5
    rear_touching = [[1.0, 80.0, 80.0, 80.0, 80.0, 80.0, 1.0]]  # at d_min on both rear rays
    assert eq1(rear_touching, 2.0, 30.0, k, front=FRONT)[0] == 0.0
    assert eq1(rear_touching, 2.0, 30.0, k)[0] == -1.0  # every column: a collision
    got = eq1([[10.0, 80.0, 20.0, 80.0, 80.0, 5.0, 25.0]], 2.0, 30.0, k, front=FRONT)[0]
    assert got == pytest.approx(-k * (1 / 20 + 1 / 5))
    assert eq1([[80.0, 80.0, 80.0, 1.5, 80.0, 80.0, 80.0]], 2.0, 30.0, k, front=FRONT)[0] == -1.0
    worst = eq1([[2.0001] * 7], 2.0, 30.0, k, front=FRONT)[0]
    assert -1.0 <= worst < -0.99  # k = d_min / 5 keeps the five front readings' value in [-1, 0]


def test_paper_static_term_counts_front_obstacles_only():
    rt = RewardTerms(PAPER)
    assert rt.k_static == pytest.approx(2.0 / 5) and rt.k_dynamic == pytest.approx(2.0 / (5 + 4))
    ob = HIT_OBSTACLE
    # an obstacle behind (rear rays 0 and 6, even inside d_min) does not count
    t = paper_terms(outcome([1.0, 80, 80, 80, 80, 80, 10.0], [ob, 0, 0, 0, 0, 0, HIT_WALL]))
    assert t["static"] == 0.0 and t["task"] == CFG.rewards.step_cost
    # the same readings on front rays do
    t = paper_terms(outcome([80, 10.0, 80, 80, 80, 20.0, 80], [0, ob, 0, 0, 0, HIT_WALL, 0]))
    assert t["static"] == pytest.approx(-(2.0 / 5) * (1 / 10 + 1 / 20))
    assert paper_terms(outcome([80, 80, 80, 1.0, 80, 80, 80], [0, 0, 0, ob, 0, 0, 0]))["static"] == -1.0
    # contact is contact wherever it is: the physics event gives -1 whatever the rays read
    assert paper_terms(outcome([80.0] * 7, [0] * 7, hit_static=True))["static"] == -1.0


def test_paper_dynamic_term_rays_over_the_front_gaps_unchanged():
    k_dyn = PAPER.sensors.d_min / (5 + 4)
    rb = HIT_ROBOT
    t = paper_terms(outcome([6.0, 80, 80, 12.0, 80, 80, 1.0], [rb, 0, 0, rb, 0, 0, rb]))
    assert t["dynamic"] == pytest.approx(-k_dyn / 12.0)  # rear robot readings ignored
    t = paper_terms(outcome([80.0] * 7, [0] * 7, gaps=[[8.0, 25.0, np.inf, np.inf]]))
    assert t["dynamic"] == pytest.approx(-k_dyn * (1 / 8 + 1 / 25))  # neighbour gaps all around, as before
    assert paper_terms(outcome([80.0] * 7, [0] * 7, gaps=[[1.0] + [np.inf] * 3]))["dynamic"] == -1.0


@pytest.mark.parametrize("config", [PAPER, SwarmConfig.from_dict({"sensors": {"n_rays": 9, "fov_deg": 300.0}})],
                         ids=["paper", "front-wide"])  # the default layout: the test above
def test_kernel_matches_reference_over_the_front_readings(config):
    rng = np.random.default_rng(1)
    s = config.sensors
    m, r, front = 300, s.n_rays, s.front_rays
    out = _random_outcome(rng, m, r)
    ranges, kinds, gaps = out.ranges, out.kinds, out.nb_gap
    res = RewardTerms(config)(out)
    n_front = len(front)
    static_d = np.where((kinds == HIT_WALL) | (kinds == HIT_OBSTACLE), ranges, np.inf)
    np.testing.assert_allclose(res[:, 0], eq1(static_d, s.d_min, s.d_max, s.d_min / n_front, front=front))
    robot_d = np.concatenate([np.where(kinds == HIT_ROBOT, ranges, np.inf)[:, list(front)], gaps], axis=1)
    np.testing.assert_allclose(res[:, 1], eq1(robot_d, s.d_min, s.d_max, s.d_min / (n_front + 4)))
    assert (res[:, :2] >= -1).all() and (res[:, :2] <= 0).all()
    if n_front < r:  # the rear readings really are left out: changing them changes nothing
        rear = [q for q in range(r) if q not in front]
        moved = StepOutcome(ranges.copy(), kinds, gaps, out.hit_static, out.hit_robot, out.arrived,
                            out.dist_before, out.dist_after)
        moved.ranges[:, rear] = rng.uniform(0, 80, (m, len(rear)))
        np.testing.assert_array_equal(RewardTerms(config)(moved), res)


@settings(max_examples=60, deadline=None)
@given(n_rays=st.integers(1, 12), fov=st.floats(0.0, 360.0), paper=st.booleans(), seed=st.integers(0, 2**31 - 1))
def test_static_term_stays_in_range_and_ignores_rear_rays_for_any_layout(n_rays, fov, paper, seed):
    sensors = {"layout": "paper"} if paper else {"n_rays": n_rays, "fov_deg": fov}
    config = SwarmConfig.from_dict({"sensors": sensors})
    s, rng = config.sensors, np.random.default_rng(seed)
    m, r = 50, s.n_rays
    ranges = rng.uniform(0, 40, (m, r))
    kinds = rng.integers(0, 4, (m, r))
    gaps = np.full((m, 4), np.inf)
    none = np.zeros(m, bool)
    res = RewardTerms(config)(StepOutcome(ranges, kinds, gaps, none, none, none, np.full(m, 9.0), np.full(m, 9.0)))
    assert (res[:, :2] >= -1).all() and (res[:, :2] <= 0).all()
    rear = [q for q in range(r) if q not in s.front_rays]
    ranges[:, rear], kinds[:, rear] = 0.5, HIT_OBSTACLE  # touching obstacles on every rear ray
    again = RewardTerms(config)(StepOutcome(ranges, kinds, gaps, none, none, none, np.full(m, 9.0), np.full(m, 9.0)))
    np.testing.assert_array_equal(again, res)
