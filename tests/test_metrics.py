"""Period metrics from real episodes: arrival, collision by partner, timeout, separation, lifelong periods."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmpqa.config import SwarmConfig
from swarmpqa.metrics import PeriodTracker
from swarmpqa.world.freespace import FreeSpace
from swarmpqa.world.geometry import circle, rect

FAR = (30.0, 30.0)


def toward_goal(env, obs: dict) -> dict:
    """Scripted controller: the action whose turn is closest to the goal bearing in the observation."""
    turns = np.asarray(env.config.robot.turn_angles)
    out = {}
    for a in env.agents:
        g = env.obs_layout.split(obs[a])["goal"]
        bearing = math.atan2(g[1], g[0])
        err = np.abs((bearing - turns + np.pi) % (2 * np.pi) - np.pi)
        out[a] = int(np.argmin(err))
    return out


def straight(env, obs: dict) -> dict:
    return {a: 0 for a in env.agents}


def run(env, obs, controller=toward_goal, limit=10_000):
    """Step until nobody is left; returns per-agent metrics and the step each period ended."""
    metrics, ended, outcomes = {}, {}, {}
    while env.agents and env.num_steps < limit:
        obs_next, _, term, trunc, infos = env.step(controller(env, obs))
        for a, info in infos.items():
            if "metrics" in info:
                assert a not in metrics or env.config.scenario.lifelong
                metrics.setdefault(a, []).append(info["metrics"])
                ended.setdefault(a, []).append(env.num_steps)
                outcomes.setdefault(a, []).append(info["outcome"])
                assert term[a] or trunc[a] or env.config.scenario.lifelong
            else:
                assert not (term[a] or trunc[a])
        obs = {a: o for a, o in obs_next.items() if a in env.agents}
    return metrics, ended, outcomes


@pytest.mark.parametrize(("start", "goal"), [((100.0, 200.0), (500.0, 200.0)), ((100.0, 60.0), (380.0, 340.0))])
def test_scripted_robot_reaches_its_goal(layout_env, start, goal):
    env, obs = layout_env([], [start], [goal], [0.3])
    metrics, ended, outcomes = run(env, obs)
    m = metrics["robot_0"][0]
    assert outcomes["robot_0"] == ["goal"]
    assert m["success"] is True and m["outcome"] == "goal" and m["partner"] is None
    assert m["steps"] == ended["robot_0"][0] == env.num_steps
    L = env.config.robot.step_length
    assert m["path_length"] == pytest.approx(m["steps"] * L, rel=1e-6)  # free flight: a full step each time
    euclid = math.dist(start, goal)
    assert euclid - env.config.robot.goal_radius <= m["path_length"] <= 1.1 * euclid
    assert m["shortest_path"] == pytest.approx(euclid, rel=0.09)
    assert 0.8 < m["path_efficiency"] <= 1.1
    reach = m["shortest_path"] - env.tracker.goal_radius
    assert m["path_efficiency"] == pytest.approx(reach / m["path_length"])
    assert m["min_separation"] is None  # nobody else around
    assert m["start"] == list(start) and m["goal"] == list(goal)
    assert env.agents == []
    assert math.dist(env.positions[0], goal) <= env.config.robot.goal_radius


@pytest.mark.parametrize(("obstacles", "starts", "headings", "partner"), [
    ([], [(570.0, 200.0)], [0.0], "wall"),
    ([circle(300.0, 200.0, 15.0)], [(250.0, 200.0)], [0.0], "obstacle"),
    ([rect(300.0, 200.0, 10.0, 60.0)], [(250.0, 180.0)], [0.0], "obstacle"),
    ([], [(250.0, 200.0), (300.0, 200.0)], [0.0, math.pi], "robot"),
])
def test_crash_ends_the_period_with_its_partner(layout_env, obstacles, starts, headings, partner):
    n = len(starts)
    env, obs = layout_env(obstacles, starts, [FAR] * n, headings)
    metrics, ended, outcomes = run(env, obs, straight)
    for i in range(n):
        m = metrics[f"robot_{i}"][0]
        assert outcomes[f"robot_{i}"] == ["collision"]
        assert m["outcome"] == "collision" and m["success"] is False
        assert m["partner"] == partner
        assert m["path_efficiency"] is None
        assert m["steps"] == ended[f"robot_{i}"][0]
        assert m["path_length"] <= m["steps"] * env.config.robot.step_length + 1e-9
    if partner == "robot":
        assert metrics["robot_0"][0]["min_separation"] == pytest.approx(0.0, abs=0.1)


def test_timeout_truncates_with_outcome_timeout(layout_env):
    env, obs = layout_env([], [(100.0, 200.0), (100.0, 300.0)], [(500.0, 200.0), (500.0, 300.0)], [0.0, 0.0],
                          max_steps=12)
    seen = []
    while env.agents:
        _, _, term, trunc, infos = env.step({a: 0 for a in env.agents})
        seen.append(env.num_steps)
        if env.num_steps < 12:
            assert not any(trunc.values()) and all("metrics" not in i for i in infos.values())
    assert seen[-1] == 12
    assert all(trunc.values()) and not any(term.values())
    for a in ("robot_0", "robot_1"):
        m = infos[a]["metrics"]
        assert infos[a]["outcome"] == "timeout" and m["outcome"] == "timeout" and not m["success"]
        assert m["steps"] == 12 and m["path_length"] == pytest.approx(60.0)
        assert m["path_efficiency"] is None and m["partner"] is None
        assert m["shortest_path"] == pytest.approx(400.0, rel=0.02)
        # the other robot passes 100 units away: beyond neighbour range, so no separation
        assert m["min_separation"] is None


def test_min_separation_of_two_passing_robots(layout_env):
    # opposite lanes 30 apart; they are level after 20 steps: rim gap 30 - 2 * radius
    env, obs = layout_env([], [(200.0, 200.0), (400.0, 230.0)], [(520.0, 200.0), (80.0, 230.0)],
                          [0.0, math.pi])
    metrics, _, _ = run(env, obs)
    for a in ("robot_0", "robot_1"):
        m = metrics[a][0]
        assert m["outcome"] == "goal"
        assert m["min_separation"] == pytest.approx(30.0 - 2 * env.config.robot.radius, abs=1e-9)
        assert m["path_length"] == pytest.approx(m["steps"] * 5.0)


def test_unreachable_goal_has_no_shortest_path(layout_env):
    wall = rect(300.0, 200.0, 10.0, 440.0)  # splits the arena
    env, obs = layout_env([wall], [(100.0, 200.0)], [(500.0, 200.0)], [math.pi / 2], max_steps=8,
                          crash_ends_period=False)
    metrics, _, outcomes = run(env, obs, straight)
    m = metrics["robot_0"][0]
    assert outcomes["robot_0"] == ["timeout"]
    assert m["shortest_path"] is None and m["path_efficiency"] is None


def test_lifelong_periods_restart_the_statistics(layout_env):
    env, obs = layout_env([], [(100.0, 200.0)], [(200.0, 200.0)], [0.0], lifelong=True, max_steps=400)
    metrics, ended, outcomes = run(env, obs)
    periods = metrics["robot_0"]
    assert len(periods) >= 3
    assert outcomes["robot_0"][-1] in ("timeout", "goal")
    assert all(o == "goal" for o in outcomes["robot_0"][:-1])
    # each period counts its own steps, from where the previous one ended
    steps = [p["steps"] for p in periods]
    assert sum(steps) == env.num_steps == 400
    np.testing.assert_array_equal(np.cumsum(steps), ended["robot_0"])
    for prev, cur in zip(periods, periods[1:]):
        assert math.dist(cur["start"], prev["goal"]) <= env.config.robot.goal_radius
        assert math.dist(cur["start"], cur["goal"]) >= env.config.scenario.min_start_goal_distance
    assert periods[0]["start"] == [100.0, 200.0] and periods[0]["steps"] == 18  # 100 units to within 10


def test_tracker_directly():
    free = FreeSpace(SwarmConfig(), [])
    t = PeriodTracker(2)
    t.begin(np.arange(2), np.array([[10.0, 10.0], [50.0, 50.0]]), np.array([[110.0, 10.0], [50.0, 150.0]]))
    t.record(np.arange(2), np.array([5.0, 4.0]), np.array([np.inf, 12.0]))
    t.record(np.array([0]), np.array([5.0]), np.array([7.0]))
    m0 = t.finish(0, "goal", None, free)
    assert m0["steps"] == 2 and m0["path_length"] == 10.0 and m0["min_separation"] == 7.0
    assert m0["path_efficiency"] == pytest.approx(m0["shortest_path"] / 10.0)
    m1 = t.finish(1, "collision", "robot", free)
    assert m1["steps"] == 1 and m1["min_separation"] == 12.0 and m1["path_efficiency"] is None
    t.begin(np.array([1]), np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]]))
    assert t.steps[1] == 0 and t.path_length[1] == 0 and np.isinf(t.min_separation[1])


def test_efficiency_counts_the_flight_to_the_goal_disc():
    """A robot stops within ``goal_radius``: a straight 40-unit period flies 30 units, efficiency 1."""
    free = FreeSpace(SwarmConfig(), [])
    start, goal = np.array([[102.0, 202.0]]), np.array([[142.0, 202.0]])  # path-grid cell centres
    for radius, want in ((10.0, 1.0), (0.0, 40.0 / 30.0)):
        t = PeriodTracker(1, goal_radius=radius)
        t.begin(np.array([0]), start, goal)
        for _ in range(6):
            t.record(np.array([0]), np.array([5.0]), np.array([np.inf]))
        m = t.finish(0, "goal", None, free)
        assert m["shortest_path"] == pytest.approx(40.0)
        assert m["path_efficiency"] == pytest.approx(want)
    with pytest.raises(ValueError, match="goal_radius"):
        PeriodTracker(2, goal_radius=-1.0)
