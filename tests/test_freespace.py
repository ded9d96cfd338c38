"""Free space: placement and passable cells, reachability and shortest paths on the path grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

import swarmpqa
from swarmpqa.config import SwarmConfig, config_from_kwargs
from swarmpqa.sensors import StaticGeometry
from swarmpqa.world.freespace import FreeSpace, FreeSpaces
from swarmpqa.world.geometry import generate_obstacles, rect

CFG = SwarmConfig()
R = CFG.robot.radius
CELL = 2 * CFG.world.grid_cell  # the path grid's cell


def centre(i: int, j: int) -> np.ndarray:
    """World coordinates of path-grid cell (row i, col j)."""
    return np.array([(j + 0.5) * CELL, (i + 0.5) * CELL])


@pytest.mark.parametrize(("a", "b"), [
    ((12, 12), (12, 137)),  # horizontal
    ((12, 12), (87, 12)),  # vertical
    ((12, 12), (87, 87)),  # diagonal
    ((12, 12), (87, 137)),  # about 31 degrees
    ((80, 10), (30, 140)),  # about -21 degrees: the octile metric's worst direction is 22.5
    ((95, 20), (60, 110)),
])
def test_shortest_path_in_an_empty_arena(a, b):
    free = FreeSpace(CFG, [])
    s, g = centre(*a), centre(*b)
    d = free.shortest_path(s, g)
    ratio = d / np.linalg.norm(g - s)
    assert 1.0 - 1e-9 <= ratio <= 1.09
    assert d == pytest.approx(free.shortest_path(g, s))  # symmetric


def test_random_long_paths_in_an_empty_arena():
    free = FreeSpace(CFG, [])
    rng = np.random.default_rng(0)
    n = 0
    while n < 40:
        s, g = rng.uniform([10, 10], [590, 390]), rng.uniform([10, 10], [590, 390])
        e = np.linalg.norm(g - s)
        if e < 150:
            continue
        ratio = free.shortest_path(s, g) / e
        # both ends snap to a cell centre (at most half a cell diagonal each); the octile metric adds
        # at most 8.3 % (1.0824 at 22.5 degrees)
        slack = CELL * math.sqrt(2) / e
        assert 1.0 - slack <= ratio <= 1.0824 * (1.0 + slack) + 1e-9
        n += 1


def test_a_wall_without_gap_splits_the_arena():
    wall = rect(300.0, 200.0, 10.0, 440.0)
    free = FreeSpace(CFG, [wall])
    left, right = np.array([100.0, 200.0]), np.array([500.0, 200.0])
    assert not free.reachable(left, right)
    assert math.isnan(free.shortest_path(left, right))
    assert free.reachable(left, np.array([100.0, 50.0]))
    assert free.shortest_path(left, np.array([100.0, 50.0])) == pytest.approx(150.0, abs=CELL)
    # no passable cell within a radius of the wall
    xs = free.cell_centers(free.passable)[:, 0]
    assert not ((xs > 295 - R) & (xs < 305 + R)).any()
    # vectorised over point arrays
    got = free.reachable(np.array([left, left, right]), np.array([right, left, right]))
    np.testing.assert_array_equal(got, [False, True, True])


def test_path_through_a_door_goes_around():
    door = 30.0  # wide enough for one robot
    top = rect(300.0, 200 + door / 2 + 110, 10.0, 220.0)
    bottom = rect(300.0, 200 - door / 2 - 110, 10.0, 220.0)
    free = FreeSpace(CFG, [top, bottom])
    s, g = np.array([202.0, 350.0]), np.array([398.0, 350.0])
    d = free.shortest_path(s, g)
    via_door = 2 * math.hypot(98.0, 350.0 - (200 + door / 2 - R))  # straight lines to the door's corner
    assert via_door <= d <= 1.09 * via_door + 2 * CELL


def test_blocked_goal_has_no_path():
    free = FreeSpace(CFG, [rect(300.0, 200.0, 40.0, 40.0)])
    assert math.isnan(free.shortest_path(np.array([100.0, 100.0]), np.array([300.0, 200.0])))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_placement_and_passable_cells_keep_their_margins(seed, obstacle_distance, walls):
    cfg = config_from_kwargs(obstacle_density=0.2, clearance=6.0)
    obs = generate_obstacles(cfg.world, np.random.default_rng(seed))
    free = FreeSpace(cfg, obs)
    dist = obstacle_distance(obs)
    for mask, margin in ((free.placeable, R + 6.0), (free.passable, R)):
        pts = free.cell_centers(mask)
        assert len(pts) > 1000
        assert dist(pts).min() >= margin - 1e-9
        assert walls(pts, 600.0, 400.0).min() >= margin - 1e-9
    assert not (free.placeable & ~free.passable).any()
    # every passable cell that is *not* marked: really within a radius of something
    blocked = free.cell_centers(~free.passable)
    near = np.minimum(dist(blocked).min(axis=1), walls(blocked, 600.0, 400.0).min(axis=1))
    assert (near <= R + 1e-9).all()


def test_main_placeable_cells_are_mutually_reachable():
    cfg = config_from_kwargs(obstacle_density=0.3)
    obs = generate_obstacles(cfg.world, np.random.default_rng(4))
    free = FreeSpace(cfg, obs)
    pts = free.cell_centers(free.main_placeable())
    assert len(pts) > 100
    assert (free.label_at(pts) == free.main_label).all()
    rng = np.random.default_rng(0)
    a, b = pts[rng.integers(len(pts), size=20)], pts[rng.integers(len(pts), size=20)]
    assert free.reachable(a, b).all()
    for s, g in zip(a[:5], b[:5]):
        d = free.shortest_path(s, g)
        assert np.isfinite(d) and d >= np.linalg.norm(g - s) - 2 * CELL


def test_main_placeable_mask_and_cells_are_formed_once_and_read_only():
    cfg = config_from_kwargs(obstacle_density=0.2)
    free = FreeSpace(cfg, generate_obstacles(cfg.world, np.random.default_rng(5)))
    mask, cells = free.main_placeable(), free.main_placeable_cells()
    np.testing.assert_array_equal(mask, free.placeable & (free.labels == free.main_label))
    np.testing.assert_array_equal(cells, np.argwhere(mask))
    assert free.main_placeable() is mask and free.main_placeable_cells() is cells
    assert not mask.flags.writeable and not cells.flags.writeable
    assert not any(a.flags.writeable for a in (free.passable, free.placeable, free.labels))  # what they rest on


def test_main_placeable_centers_are_formed_once_and_read_only():
    cfg = config_from_kwargs(obstacle_density=0.2)
    free = FreeSpace(cfg, generate_obstacles(cfg.world, np.random.default_rng(5)))
    got = free.main_placeable_centers()
    np.testing.assert_array_equal(got, free.cell_centers(free.main_placeable()))
    assert free.main_placeable_centers() is got and not got.flags.writeable
    with pytest.raises(ValueError):
        got[0, 0] = -1.0
    points = [np.array([37.5, 211.25]), np.array([0.1, 399.9]), np.array([1e-9, 3.0])]
    for xy in points + list(np.random.default_rng(0).uniform([0, 0], [600, 400], size=(50, 2))):
        np.testing.assert_array_equal(free.distances_to_main_placeable(xy), np.linalg.norm(got - xy, axis=1))


def test_distance_field_is_cached_per_goal_cell():
    free = FreeSpace(CFG, [rect(300.0, 200.0, 10.0, 200.0)])
    f1 = free.distance_field(np.array([100.0, 100.0]))
    f2 = free.distance_field(np.array([101.0, 101.0]))  # same cell
    assert f1 is f2
    assert f1[free.grid.index(np.array([100.0, 100.0]))] == 0.0
    assert np.isinf(f1[~free.passable]).all()


def test_distance_field_cache_is_bounded_least_recently_used():
    free = FreeSpace(CFG, [rect(300.0, 200.0, 10.0, 200.0)])
    field_bytes = free.passable.size * 8
    free.FIELD_CACHE_BYTES = 3 * field_bytes  # room for three fields
    goals = [np.array([50.0 + 40 * k, 60.0]) for k in range(5)]
    first = free.distance_field(goals[0])
    free.distance_field(goals[1])
    free.distance_field(goals[2])
    assert free.distance_field(goals[0]) is first  # a hit refreshes it
    free.distance_field(goals[3])  # evicts goals[1], the least recently used
    free.distance_field(goals[4])  # evicts goals[2]
    assert len(free._fields) == 3
    assert free.distance_field(goals[0]) is first
    again = free.distance_field(goals[1])  # recomputed, same values
    np.testing.assert_array_equal(again, FreeSpace(CFG, [rect(300.0, 200.0, 10.0, 200.0)]).distance_field(goals[1]))


@pytest.mark.parametrize("seed", [0, 1])
def test_astar_shortest_paths_match_the_dijkstra_field(seed):
    cfg = config_from_kwargs(obstacle_density=0.25)
    obs = generate_obstacles(cfg.world, np.random.default_rng(seed))
    free = FreeSpace(cfg, obs)
    pts = free.cell_centers(free.main_placeable())
    rng = np.random.default_rng(seed)
    for _ in range(6):
        goal = pts[rng.integers(len(pts))]
        starts = pts[rng.integers(len(pts), size=8)]
        fresh = FreeSpace(cfg, obs)  # no cached field: shortest_path runs A*
        astar = [fresh.shortest_path(s, goal) for s in starts]
        field = free.distance_field(goal)
        want = [field[free.grid.index(s)] for s in starts]
        np.testing.assert_allclose(astar, want, rtol=1e-9)


def test_shortest_path_answers_are_kept_per_cell_pair_and_bounded(monkeypatch):
    from swarmpqa.world import _grid_kernels

    cfg = config_from_kwargs(obstacle_density=0.2)
    obs = generate_obstacles(cfg.world, np.random.default_rng(3))
    free = FreeSpace(cfg, obs)
    pts = free.cell_centers(free.main_placeable())
    pairs = [(pts[i], pts[-1 - i]) for i in range(5)]
    want = [FreeSpace(cfg, obs).shortest_path(s, g) for s, g in pairs]
    calls = []
    astar = _grid_kernels.astar
    monkeypatch.setattr(_grid_kernels, "astar", lambda *a: calls.append(a) or astar(*a))
    free.PATH_CACHE_SIZE = 3
    got = [free.shortest_path(s, g) for s, g in pairs]
    assert got == want and len(calls) == 5 and len(free._paths) == 3  # the two oldest dropped
    nudged = [free.shortest_path(s + 0.1, g - 0.1) for s, g in pairs[2:]]  # the same cells: kept answers
    assert nudged == want[2:] and len(calls) == 5
    assert free.shortest_path(*pairs[0]) == want[0] and len(calls) == 6  # dropped: searched again


def _map(cfg, seed):
    obstacles = generate_obstacles(cfg.world, np.random.default_rng(seed))
    return obstacles, StaticGeometry(obstacles, cfg)


def test_free_spaces_give_one_free_space_per_map_and_config():
    cfg = config_from_kwargs(obstacle_density=0.2)
    spaces = FreeSpaces(8)
    first = spaces.get(cfg, *_map(cfg, 1))
    assert spaces.get(cfg, *_map(cfg, 1)) is first  # the same map drawn again (new objects)
    other = spaces.get(cfg, *_map(cfg, 2))
    assert other is not first and not np.array_equal(other.passable, first.passable)
    wider = config_from_kwargs(obstacle_density=0.2, clearance=6.0)  # a field the free space reads
    assert spaces.get(wider, *_map(cfg, 1)) is not first
    assert len(spaces) == 3
    # what a kept free space answers is what a new one answers
    fresh = FreeSpace(cfg, _map(cfg, 1)[0])
    for name in ("passable", "placeable", "labels"):
        assert np.array_equal(getattr(first, name), getattr(fresh, name))
    pts = fresh.cell_centers(fresh.main_placeable())[::53]
    assert [first.shortest_path(a, b) for a, b in zip(pts, pts[::-1])] == \
        [fresh.shortest_path(a, b) for a, b in zip(pts, pts[::-1])]


def test_free_spaces_keep_the_most_recently_drawn_maps():
    cfg = config_from_kwargs(obstacle_density=0.1)
    spaces = FreeSpaces(2)
    a, b = spaces.get(cfg, *_map(cfg, 1)), spaces.get(cfg, *_map(cfg, 2))
    assert spaces.get(cfg, *_map(cfg, 1)) is a  # drawn again: now the most recent
    spaces.get(cfg, *_map(cfg, 3))  # drops map 2, the least recently drawn
    assert len(spaces) == 2 and spaces.get(cfg, *_map(cfg, 1)) is a and spaces.get(cfg, *_map(cfg, 2)) is not b
    with pytest.raises(ValueError, match="size"):
        FreeSpaces(0)


def test_worlds_of_a_batch_on_one_map_share_its_free_space():
    venv = swarmpqa.vector_env(3, n_agents=2, obstacle_density=0.2)
    venv.reset(seed=[7, 7, 8])
    free = venv.batch.free
    assert free[0] is free[1] and free[2] is not free[0]
