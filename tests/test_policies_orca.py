"""Tests of policies.orca (needs the optional pyrvo package)."""

import math

import numpy as np
import pytest

pytest.importorskip("pyrvo")

from policies.common import live_only, rollout, summarise  # noqa: E402
from policies.orca import ORCAConfig, _edge_distance, make, obstacle_polygons  # noqa: E402
from swarmpqa import parallel_env  # noqa: E402
from swarmpqa.world.geometry import circle, rect  # noqa: E402


def _area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def test_obstacles_become_ccw_polygons_that_cover_them_plus_four_walls():
    clockwise = rect(100, 100, 30, 20)
    clockwise = type(clockwise)("rect", clockwise.center, clockwise.radius, clockwise.vertices[::-1])
    polys = obstacle_polygons([clockwise, circle(300, 200, 15)], 600, 400, circle_sides=10)
    assert len(polys) == 2 + 4
    assert all(_area(p) > 0 for p in polys)
    # the circle's polygon contains the circle: every side at least one radius from the centre
    edges = np.stack([polys[1], np.roll(polys[1], -1, axis=0)], axis=1)
    assert _edge_distance(np.array([300.0, 200.0]), edges) >= 15 - 1e-9
    # the walls enclose the arena without entering it
    walls = np.concatenate(polys[2:])
    inside = (walls[:, 0] > 0) & (walls[:, 0] < 600) & (walls[:, 1] > 0) & (walls[:, 1] < 400)
    assert not inside.any()


def test_edge_distance_matches_brute_force():
    rng = np.random.default_rng(0)
    edges = rng.uniform(0, 10, (7, 2, 2))
    pts = rng.uniform(0, 10, (5, 3, 2))
    t = np.linspace(0, 1, 2001)
    dense = edges[:, None, 0] + t[None, :, None] * (edges[:, None, 1] - edges[:, None, 0])  # (7, T, 2)
    brute = np.linalg.norm(pts[..., None, None, :] - dense, axis=-1).min(axis=(-1, -2))
    assert np.allclose(_edge_distance(pts, edges), brute, atol=1e-2)


def test_head_on_swap_in_open_field_without_contact():
    env = parallel_env(n_agents=2, obstacle_density=0.0, max_steps=200)
    policy = make(env)
    obs, infos = env.reset(seed=0, options={"starts": [[200, 200], [400, 200]],
                                            "goals": [[400, 200], [200, 200]], "headings": [0, math.pi]})
    policy.reset(obs, infos)
    outcomes = {}
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(live_only(env, obs), infos))
        outcomes |= {a: i["outcome"] for a, i in infos.items() if i["outcome"]}
    assert outcomes == {"robot_0": "goal", "robot_1": "goal"}


def test_reaches_goals_among_obstacles_without_static_collisions():
    env = parallel_env(n_agents=8, obstacle_density=0.1, max_steps=400)
    res = summarise(rollout(env, make(env), episodes=2, seed=0))
    assert res["success"] >= 0.8
    assert res["collision"] <= 0.1


def test_rebuilds_for_a_new_map_and_is_deterministic():
    env = parallel_env(n_agents=3, obstacle_density=0.1, max_steps=50)
    policy = make(env)
    traces = []
    for seed in (0, 1, 0):
        obs, infos = env.reset(seed=seed)
        policy.reset(obs, infos)
        edges = policy._edges.copy()
        trace = []
        while env.agents:
            actions = policy.act(live_only(env, obs), infos)
            trace.append(sorted(actions.items()))
            obs, _, _, _, infos = env.step(actions)
        traces.append((edges, trace))
    assert traces[0][0].shape != traces[1][0].shape or not np.allclose(traces[0][0], traces[1][0])
    assert np.allclose(traces[0][0], traces[2][0]) and traces[0][1] == traces[2][1]


def test_config_validation_and_round_trip(tmp_path):
    with pytest.raises(ValueError, match="orca.time_horizon"):
        ORCAConfig(time_horizon=0)
    with pytest.raises(ValueError, match="orca.guidance"):
        ORCAConfig(guidance="astar")
    env = parallel_env(n_agents=2, obstacle_density=0.0)
    with pytest.raises(ValueError, match="unknown orca option"):
        make(env, horizon=3)
    p = make(env, time_horizon=5.0)
    p.save(tmp_path)
    make(env, time_horizon=5.0).load(tmp_path)
    with pytest.raises(ValueError, match="config"):
        make(env).load(tmp_path)
