"""Sonar and neighbour sensing against hand-built layouts with analytic answers, and against pymunk."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from swarmpqa import parallel_env
from swarmpqa.codes import HIT_NOTHING, HIT_OBSTACLE, HIT_ROBOT, HIT_WALL, OBSTACLE, ROBOT, WALL
from swarmpqa.config import SwarmConfig, config_from_kwargs
from swarmpqa.sensors import SonarModel, StaticGeometry
from swarmpqa.world.geometry import circle, polygon, rect

CFG = SwarmConfig()
R = CFG.robot.radius  # 5
MAX = CFG.sensors.max_range  # 80
MID = CFG.sensors.n_rays // 2  # the ray straight ahead
BOTTOM, RIGHT, TOP, LEFT = 0, 1, 2, 3  # wall ids (the physics world's order)


def sense(positions, headings, obstacles=(), in_space=None, config=CFG, observers=None):
    positions = np.asarray(positions, float).reshape(-1, 2)
    n = len(positions)
    in_space = np.ones(n, bool) if in_space is None else np.asarray(in_space, bool)
    observers = np.arange(n) if observers is None else np.asarray(observers)
    geo = StaticGeometry(list(obstacles), config)
    return SonarModel(config).sense(geo, positions, np.asarray(headings, float).reshape(n), in_space, observers)


def test_ray_angles_run_right_to_left():
    ang = np.degrees(CFG.sensors.ray_angles)
    np.testing.assert_allclose(ang, [-90, -60, -30, 0, 30, 60, 90])


@pytest.mark.parametrize(("heading", "pos", "wall", "gap"), [
    (0.0, (560.0, 200.0), RIGHT, 600 - 560 - R),
    (math.pi / 2, (300.0, 340.0), TOP, 400 - 340 - R),
    (math.pi, (47.0, 200.0), LEFT, 47 - R),
    (-math.pi / 2, (300.0, 12.5), BOTTOM, 12.5 - R),
])
def test_facing_each_wall(heading, pos, wall, gap):
    rd = sense([pos], [heading])
    assert rd.kinds[0, MID] == HIT_WALL
    assert rd.hit_ids[0, MID] == wall
    assert rd.ranges[0, MID] == pytest.approx(gap, abs=1e-9)


def test_wall_beyond_max_range_reads_nothing():
    rd = sense([(300.0, 200.0)], [0.0])  # 295 units of free rim distance to the right wall
    assert rd.kinds[0, MID] == HIT_NOTHING
    assert rd.hit_ids[0, MID] == -1
    assert rd.ranges[0, MID] == MAX
    # just inside / just outside the cap
    near = sense([(600 - R - MAX + 0.5, 200.0)], [0.0])
    assert near.kinds[0, MID] == HIT_WALL and near.ranges[0, MID] == pytest.approx(MAX - 0.5)
    far = sense([(600 - R - MAX - 0.5, 200.0)], [0.0])
    assert far.kinds[0, MID] == HIT_NOTHING and far.ranges[0, MID] == MAX


def test_oblique_wall_distance():
    # the ray at +30 degrees (index 4) from heading 0 meets the top wall after (400 - y) / sin 30
    y = 370.0
    rd = sense([(100.0, y)], [0.0])
    assert rd.kinds[0, 4] == HIT_WALL and rd.hit_ids[0, 4] == TOP
    assert rd.ranges[0, 4] == pytest.approx((400 - y) / math.sin(math.radians(30)) - R)
    assert rd.ranges[0, 5] == pytest.approx((400 - y) / math.sin(math.radians(60)) - R)
    assert rd.ranges[0, 6] == pytest.approx(400 - y - R)


def test_index_zero_is_rightmost():
    # heading +x: right is -y. A robot near the bottom wall sees it on ray 0 only.
    rd = sense([(300.0, 30.0)], [0.0])
    assert rd.kinds[0, 0] == HIT_WALL and rd.hit_ids[0, 0] == BOTTOM
    assert rd.ranges[0, 0] == pytest.approx(30 - R)
    assert rd.kinds[0, 6] == HIT_NOTHING
    # an obstacle on the left (+y) shows on the last ray
    rd = sense([(300.0, 200.0)], [0.0], [circle(300.0, 240.0, 10.0)])
    assert rd.kinds[0, 6] == HIT_OBSTACLE and rd.ranges[0, 6] == pytest.approx(40 - 10 - R)
    assert rd.kinds[0, 0] == HIT_NOTHING


def test_circle_dead_ahead_and_off_axis():
    obs = [circle(150.0, 200.0, 10.0), circle(250.0, 206.0, 10.0)]
    rd = sense([(100.0, 200.0), (200.0, 200.0)], [0.0, 0.0], obs, in_space=[False, False])
    assert rd.kinds[0, MID] == HIT_OBSTACLE and rd.hit_ids[0, MID] == 0
    assert rd.ranges[0, MID] == pytest.approx(150 - 10 - 100 - R)
    # the second circle is 6 above the axis: the ray enters at x = 250 - sqrt(10^2 - 6^2)
    assert rd.kinds[1, MID] == HIT_OBSTACLE and rd.hit_ids[1, MID] == 1
    assert rd.ranges[1, MID] == pytest.approx(250 - 8 - 200 - R)
    # the 30-degree ray misses it (closest approach > radius)
    assert rd.kinds[1, 4] == HIT_NOTHING


def test_circle_behind_is_not_seen():
    rd = sense([(200.0, 200.0)], [0.0], [circle(170.0, 200.0, 10.0)])
    assert (rd.kinds[0] == HIT_NOTHING).all()


def test_rectangle_and_rotated_rectangle():
    rd = sense([(100.0, 200.0)], [0.0], [rect(150.0, 200.0, 20.0, 40.0)])
    assert rd.kinds[0, MID] == HIT_OBSTACLE and rd.ranges[0, MID] == pytest.approx(140 - 100 - R)
    # the rectangle's top edge y=220 on the 30-degree ray? it passes above (y at x=140 is 223)
    assert rd.kinds[0, 4] == HIT_NOTHING
    # a 20 x 20 square turned 45 degrees: its left corner is at x = 150 - 10*sqrt(2)
    sq = rect(150.0, 200.0, 20.0, 20.0, math.pi / 4)
    rd = sense([(100.0, 201.0)], [0.0], [sq])
    # one unit above the corner, the ray meets the upper-left edge (slope +1) at x = corner + 1
    corner = 150 - 10 * math.sqrt(2)
    assert rd.kinds[0, MID] == HIT_OBSTACLE
    assert rd.ranges[0, MID] == pytest.approx(corner + 1 - 100 - R)


def test_rotated_heading_rotates_rays():
    # the same geometry seen with heading 90 degrees: the obstacle above is straight ahead
    rd = sense([(300.0, 200.0)], [math.pi / 2], [rect(300.0, 250.0, 40.0, 10.0)])
    assert rd.kinds[0, MID] == HIT_OBSTACLE and rd.ranges[0, MID] == pytest.approx(245 - 200 - R)
    # ray 0 points to the right of a robot heading +y, i.e. +x
    rd = sense([(570.0, 200.0)], [math.pi / 2])
    assert rd.kinds[0, 0] == HIT_WALL and rd.hit_ids[0, 0] == RIGHT
    assert rd.ranges[0, 0] == pytest.approx(600 - 570 - R)


def test_robot_ahead_is_kind_robot():
    rd = sense([(100.0, 200.0), (140.0, 200.0), (100.0, 230.0)], [0.0, 0.0, 0.0])
    assert rd.kinds[0, MID] == HIT_ROBOT and rd.hit_ids[0, MID] == 1
    assert rd.ranges[0, MID] == pytest.approx(40 - 2 * R)
    assert rd.kinds[0, 6] == HIT_ROBOT and rd.hit_ids[0, 6] == 2  # robot 2 on the left
    assert rd.ranges[0, 6] == pytest.approx(30 - 2 * R)
    # robot 1 does not see robot 0 behind it
    assert HIT_ROBOT not in rd.kinds[1, MID - 2:MID + 3]


def test_robot_in_front_of_obstacle_hides_it():
    rd = sense([(100.0, 200.0), (130.0, 200.0)], [0.0, 0.0], [circle(170.0, 200.0, 10.0)])
    assert rd.kinds[0, MID] == HIT_ROBOT and rd.ranges[0, MID] == pytest.approx(30 - 2 * R)
    rd = sense([(100.0, 200.0), (130.0, 200.0)], [0.0, 0.0], [circle(170.0, 200.0, 10.0)], in_space=[True, False])
    assert rd.kinds[0, MID] == HIT_OBSTACLE and rd.ranges[0, MID] == pytest.approx(160 - 100 - R)


def test_robots_out_of_the_world_are_invisible():
    pos = [(300.0, 200.0), (330.0, 200.0), (300.0, 240.0)]
    rd = sense(pos, [0.0, 0.0, 0.0], in_space=[True, False, True])
    assert rd.kinds[0, MID] == HIT_NOTHING
    assert 1 not in rd.nb_index[0]
    assert rd.nb_index[0, 0] == 2


def test_only_observers_get_rows():
    pos = [(300.0, 200.0), (330.0, 200.0), (300.0, 240.0)]
    full = sense(pos, [0.0, 1.0, 2.0])
    part = sense(pos, [0.0, 1.0, 2.0], observers=[2, 0])
    np.testing.assert_array_equal(part.observers, [2, 0])
    np.testing.assert_allclose(part.ranges, full.ranges[[2, 0]])
    np.testing.assert_array_equal(part.kinds, full.kinds[[2, 0]])
    np.testing.assert_array_equal(part.nb_index, full.nb_index[[2, 0]])


def test_k_nearest_neighbours_sorted_padded_and_cut():
    cfg = config_from_kwargs(k_neighbors=6)
    c = np.array([300.0, 200.0])
    # robots 1..5 at distances 50, 20, 70, 30, 90 in different directions
    dist = [50.0, 20.0, 70.0, 30.0, 90.0]
    ang = [0.3, 2.0, -1.2, 3.0, -2.5]
    pos = [c] + [c + d * np.array([math.cos(a), math.sin(a)]) for d, a in zip(dist, ang)]
    rd = sense(pos, np.zeros(6), config=cfg)
    np.testing.assert_array_equal(rd.nb_index[0], [2, 4, 1, 3, -1, -1])  # 90 > neighbor_range 80
    np.testing.assert_allclose(rd.nb_dist[0, :4], [20, 30, 50, 70])
    assert np.isinf(rd.nb_dist[0, 4:]).all()
    # with k = 2 only the two nearest remain
    rd = sense(pos, np.zeros(6), config=config_from_kwargs(k_neighbors=2))
    np.testing.assert_array_equal(rd.nb_index[0], [2, 4])
    # a shorter neighbour range cuts at the centre-to-centre distance
    rd = sense(pos, np.zeros(6), config=config_from_kwargs(k_neighbors=6, neighbor_range=40.0))
    np.testing.assert_array_equal(rd.nb_index[0], [2, 4, -1, -1, -1, -1])
    # a lone robot sees nobody
    rd = sense([c], [0.0], config=cfg)
    assert (rd.nb_index == -1).all() and np.isinf(rd.nb_dist).all()


def test_neighbours_across_bucket_cells_match_brute_force():
    rng = np.random.default_rng(3)
    n = 60
    pos = np.stack([rng.uniform(0, 600, n), rng.uniform(0, 400, n)], axis=1)
    cfg = config_from_kwargs(k_neighbors=5)
    rd = sense(pos, rng.uniform(-math.pi, math.pi, n), config=cfg)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    d[np.diag_indices(n)] = np.inf
    for i in range(n):
        order = np.argsort(d[i], kind="stable")
        want = [j for j in order[:5] if d[i, j] <= cfg.sensors.neighbor_range]
        got = [j for j in rd.nb_index[i] if j >= 0]
        assert got == want
        np.testing.assert_allclose(rd.nb_dist[i, :len(want)], d[i, want])


def test_obstacle_ids_follow_the_obstacle_list():
    obs = [rect(500.0, 100.0, 20.0, 20.0), circle(150.0, 200.0, 10.0), rect(100.0, 260.0, 30.0, 20.0)]
    rd = sense([(100.0, 200.0)], [0.0], obs)
    assert rd.hit_ids[0, MID] == 1
    assert rd.hit_ids[0, 6] == 2 and rd.ranges[0, 6] == pytest.approx(250 - 200 - R)


# ---------------------------------------------------------------------------- cross-check with pymunk
def _pymunk_readings(env, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray casts of robot ``i`` with pymunk's own segment query on the env's space."""
    cfg = env.config
    world = env.world
    body = world.bodies[i]
    own = next(iter(body.shapes))
    saved = own.filter
    own.filter = pymunk.ShapeFilter(group=1)
    query = pymunk.ShapeFilter(group=1)
    p = world.positions[i]
    reach = cfg.robot.radius + cfg.sensors.max_range
    ranges, kinds, ids = [], [], []
    try:
        for a in cfg.sensors.ray_angles:
            u = np.array([math.cos(world.headings[i] + a), math.sin(world.headings[i] + a)])
            hit = world.space.segment_query_first(tuple(p), tuple(p + reach * u), 0.0, query)
            if hit is None:
                ranges.append(cfg.sensors.max_range)
                kinds.append(HIT_NOTHING)
                ids.append(-1)
                continue
            t = hit.alpha * reach
            kind, ident = world._owner[hit.shape.body.id]
            ranges.append(min(max(t - cfg.robot.radius, 0.0), cfg.sensors.max_range))
            kinds.append({WALL: HIT_WALL, OBSTACLE: HIT_OBSTACLE, ROBOT: HIT_ROBOT}[kind])
            ids.append(ident)
    finally:
        own.filter = saved
    return np.array(ranges), np.array(kinds), np.array(ids)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_pymunk_segment_queries_on_random_maps(seed):
    env = parallel_env(n_agents=12, obstacle_density=0.25, n_rays=15, fov_deg=270.0, max_range=120.0,
                       crash_ends_period=False)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    checked = 0
    for _ in range(3):  # a few poses per map: after random steps
        for _ in range(5):
            if env.agents:
                env.step({a: int(rng.integers(6)) for a in env.agents})
        live = np.flatnonzero(env.world.in_space)
        rd = env.sensor_model.sense(env.geometry, env.positions, env.headings, env.world.in_space, live)
        for k, i in enumerate(live):
            ranges, kinds, ids = _pymunk_readings(env, int(i))
            np.testing.assert_allclose(rd.ranges[k], ranges, rtol=1e-6, atol=1e-6)
            hit = kinds != HIT_NOTHING
            # kinds and ids agree wherever the hit is not a tie at the range cap
            np.testing.assert_array_equal(rd.kinds[k][rd.ranges[k] < env.config.sensors.max_range - 1e-6],
                                          kinds[ranges < env.config.sensors.max_range - 1e-6])
            np.testing.assert_array_equal(rd.hit_ids[k][hit & (ranges < env.config.sensors.max_range - 1e-6)],
                                          ids[hit & (ranges < env.config.sensors.max_range - 1e-6)])
            checked += len(ranges)
    assert checked >= 3 * 12 * 15


def test_random_polygons_match_pymunk():
    rng = np.random.default_rng(7)
    obs = [polygon(x, y, 25.0, rng) for x, y in ((200.0, 200.0), (320.0, 150.0), (300.0, 280.0))]
    space = pymunk.Space()
    for ob in obs:
        body = pymunk.Body(body_type=pymunk.Body.STATIC)
        space.add(body, pymunk.Poly(body, ob.vertices))
    pos = np.stack([rng.uniform(150, 380, 200), rng.uniform(100, 330, 200)], axis=1)
    # valid poses only: the robot's disc clear of every polygon
    pos = pos[[space.point_query_nearest(tuple(p), R, pymunk.ShapeFilter()) is None for p in pos]]
    assert len(pos) > 50
    hd = rng.uniform(-math.pi, math.pi, len(pos))
    rd = sense(pos, hd, obs, in_space=np.zeros(len(pos), bool))
    reach = R + MAX
    n_hits = 0
    for k, p in enumerate(pos):
        for q, a in enumerate(CFG.sensors.ray_angles):
            u = np.array([math.cos(hd[k] + a), math.sin(hd[k] + a)])
            hit = space.segment_query_first(tuple(p), tuple(p + reach * u), 0.0, pymunk.ShapeFilter())
            if hit is None or hit.alpha * reach - R >= MAX:
                assert rd.kinds[k, q] in (HIT_NOTHING, HIT_WALL)
                continue
            n_hits += 1
            assert rd.kinds[k, q] == HIT_OBSTACLE
            assert obs[rd.hit_ids[k, q]].vertices is not None
            assert rd.ranges[k, q] == pytest.approx(hit.alpha * reach - R, rel=1e-6, abs=1e-6)
    assert n_hits > 100


# ---------------------------------------------------------------------------- the paper's sensor layout
PAPER = config_from_kwargs(sensor_layout="paper")


def test_paper_layout_rear_obstacle_is_seen_by_a_rear_ray_only():
    # a circle 40 units away at +150 degrees (behind-left) of a robot heading +x: only ray 6 (+150) meets it
    c = np.array([200.0, 200.0]) + 40.0 * np.array([math.cos(math.radians(150)), math.sin(math.radians(150))])
    rd = sense([(200.0, 200.0)], [0.0], [circle(*c, 8.0)], config=PAPER)
    assert rd.kinds[0, 6] == HIT_OBSTACLE and rd.hit_ids[0, 6] == 0
    assert rd.ranges[0, 6] == pytest.approx(40 - 8 - R)
    assert (rd.kinds[0, :6] == HIT_NOTHING).all() and (rd.ranges[0, :6] == MAX).all()
    # mirrored to -150 degrees (behind-right): ray 0 only
    c[1] = 200.0 - (c[1] - 200.0)
    rd = sense([(200.0, 200.0)], [0.0], [circle(*c, 8.0)], config=PAPER)
    assert rd.kinds[0, 0] == HIT_OBSTACLE and rd.ranges[0, 0] == pytest.approx(40 - 8 - R)
    assert (rd.kinds[0, 1:] == HIT_NOTHING).all()
    # the default layout (all rays in front) does not see it at all
    assert (sense([(200.0, 200.0)], [0.0], [circle(*c, 8.0)]).kinds[0] == HIT_NOTHING).all()


def test_paper_layout_ray_directions_against_the_walls():
    # in the bottom-left corner facing +x: the walls at y=0 and x=0 give analytic readings per ray
    x, y = 30.0, 20.0
    rd = sense([(x, y)], [0.0], config=PAPER)
    d = {q: rd.ranges[0, q] for q in range(7)}
    assert rd.kinds[0, 1] == HIT_WALL and rd.hit_ids[0, 1] == BOTTOM and d[1] == pytest.approx(y - R)  # -90
    assert rd.hit_ids[0, 2] == BOTTOM and d[2] == pytest.approx(y * math.sqrt(2) - R)  # -45
    # -150: down-left; it meets the left wall (x / cos 30 = 34.6) before the bottom wall (y / sin 30 = 40)
    assert rd.hit_ids[0, 0] == LEFT and d[0] == pytest.approx(x / math.cos(math.radians(30)) - R)
    # +150: up-left, meets the left wall after x / cos 30
    assert rd.hit_ids[0, 6] == LEFT and d[6] == pytest.approx(x / math.cos(math.radians(30)) - R)
    assert rd.kinds[0, 3] == HIT_NOTHING and rd.kinds[0, 4] == HIT_NOTHING and rd.kinds[0, 5] == HIT_NOTHING


def test_paper_layout_matches_pymunk_segment_queries():
    env = parallel_env(n_agents=10, obstacle_density=0.2, sensor_layout="paper", crash_ends_period=False)
    env.reset(seed=4)
    live = np.flatnonzero(env.world.in_space)
    rd = env.sensor_model.sense(env.geometry, env.positions, env.headings, env.world.in_space, live)
    for k, i in enumerate(live):
        ranges, _, _ = _pymunk_readings(env, int(i))
        np.testing.assert_allclose(rd.ranges[k], ranges, rtol=1e-6, atol=1e-6)
    assert (rd.ranges[:, [0, 6]] < MAX).any()  # some rear ray sees something on this map
