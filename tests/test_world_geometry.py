"""Obstacle shapes, random generation at a target density, and occupancy rasterisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmpqa.config import WorldConfig
from swarmpqa.world.geometry import (
    Grid,
    Obstacle,
    circle,
    generate_obstacles,
    occupancy,
    polygon,
    random_obstacle,
    rasterise,
    rect,
    wall_margin,
)


def shoelace(v: np.ndarray) -> float:
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@pytest.mark.parametrize("shapes", [("rect",), ("circle",), ("polygon",), ("rect", "circle", "polygon")])
@pytest.mark.parametrize("density", [0.0, 0.1, 0.2, 0.3])
def test_generated_density_within_one_point(shapes, density):
    world = WorldConfig(obstacle_density=density, obstacle_shapes=shapes)
    grid = Grid.for_world(world)
    for seed in range(3):
        obs = generate_obstacles(world, np.random.default_rng(seed))
        assert {o.kind for o in obs} <= set(shapes)
        measured = occupancy(obs, grid).mean()
        assert abs(measured - density) <= 0.01, (seed, measured)
        if density == 0.0:
            assert obs == []


def test_generation_is_deterministic_per_seed():
    world = WorldConfig(obstacle_density=0.2)
    a = generate_obstacles(world, np.random.default_rng(5))
    b = generate_obstacles(world, np.random.default_rng(5))
    c = generate_obstacles(world, np.random.default_rng(6))
    assert a == b
    assert a != c


def test_obstacle_sizes_and_centres_follow_the_config():
    world = WorldConfig(obstacle_size=(20.0, 40.0))
    rng = np.random.default_rng(0)
    for shape in ("rect", "circle", "polygon"):
        for _ in range(50):
            ob = random_obstacle(world, rng, shape)
            assert ob.kind == shape
            assert 0 <= ob.center[0] <= world.width and 0 <= ob.center[1] <= world.height
            if shape == "circle":
                assert 10.0 <= ob.radius <= 20.0 and ob.vertices is None
            elif shape == "rect":
                v = np.asarray(ob.vertices)
                sides = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
                assert ((sides >= 20.0 - 1e-9) & (sides <= 40.0 + 1e-9)).all()
                assert shoelace(v) > 0  # counter-clockwise
            else:
                v = np.asarray(ob.vertices)
                assert 5 <= len(v) <= 7
                np.testing.assert_allclose(np.linalg.norm(v - ob.center, axis=1), ob.radius)
                assert 10.0 <= ob.radius <= 20.0
                # convex and counter-clockwise: every turn is to the left
                e = np.roll(v, -1, axis=0) - v
                cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
                assert (cross > 0).all()


@pytest.mark.parametrize("ob", [
    circle(100.3, 80.7, 20.0),
    circle(50.0, 50.0, 7.5),
    rect(120.0, 90.0, 30.0, 50.0),
    rect(120.0, 90.0, 30.0, 50.0, 0.3),
    rect(90.0, 90.0, 12.0, 44.0, 2.2),
    polygon(100.0, 100.0, 25.0, np.random.default_rng(1)),
])
def test_rasterised_area_matches_the_shape(ob):
    grid = Grid(1.0, (250, 250))
    (r0, r1, c0, c1), mask = rasterise(ob, grid)
    area = mask.sum() * grid.cell**2
    true = math.pi * ob.radius**2 if ob.vertices is None else shoelace(np.asarray(ob.vertices))
    assert area == pytest.approx(true, rel=0.04)
    full = occupancy([ob], grid)
    assert full.sum() == mask.sum()
    assert full[r0:r1, c0:c1].sum() == mask.sum()


def _distance_to_outline(points: np.ndarray, ob: Obstacle) -> np.ndarray:
    if ob.vertices is None:
        return np.linalg.norm(points - ob.center, axis=1) - ob.radius
    v = np.asarray(ob.vertices)
    e = np.roll(v, -1, axis=0) - v
    nrm = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
    rel = points[:, None] - v[None]
    side = (rel * nrm).sum(-1).max(axis=1)
    t = np.clip((rel * e).sum(-1) / (e * e).sum(1), 0, 1)
    seg = np.linalg.norm(rel - t[..., None] * e, axis=-1).min(axis=1)
    return np.where(side <= 0, side, seg)


@pytest.mark.parametrize("inflate", [0.0, 5.0, 9.0])
@pytest.mark.parametrize("ob", [
    rect(60.0, 60.0, 30.0, 20.0, 0.5),
    Obstacle("polygon", (60.0, 60.0), 20.0,  # regular pentagon: obtuse corners
             tuple((60 + 20 * math.cos(a), 60 + 20 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 5, False))),
    Obstacle("polygon", (60.0, 60.0), 20.0, ((40.0, 55.0), (80.0, 60.0), (40.0, 65.0))),  # acute tip
    circle(60.0, 60.0, 15.0),
])
def test_inflated_raster_is_exactly_the_grown_shape(ob, inflate):
    """A cell is marked exactly when its centre lies within ``inflate`` of the obstacle."""
    grid = Grid(0.5, (240, 240))
    occ = occupancy([ob], grid, inflate)
    X, Y = grid.centers(0, 240, 0, 240)
    d = _distance_to_outline(np.stack([X.ravel(), Y.ravel()], axis=1), ob).reshape(X.shape)
    assert not (occ & (d > inflate + 1e-9)).any()
    assert not (~occ & (d <= inflate - 1e-9)).any()


def test_circle_polygon_outline_covers_the_circle():
    ob = circle(10.0, 20.0, 5.0)
    poly = ob.as_polygon(12)
    t = np.linspace(0, 2 * np.pi, 400)
    pts = np.stack([10 + 5 * np.cos(t), 20 + 5 * np.sin(t)], axis=1)
    e = np.roll(poly, -1, axis=0) - poly
    nrm = np.stack([e[:, 1], -e[:, 0]], axis=1)
    assert ((((pts[:, None] - poly[None]) * nrm).sum(-1)) <= 1e-9).all()


def test_grid_index_and_wall_margin():
    grid = Grid.for_world(WorldConfig())
    assert grid.shape == (200, 300)
    rows, cols = grid.index(np.array([[0.1, 0.1], [599.9, 399.9], [-5.0, 1000.0], [3.0, 5.0]]))
    np.testing.assert_array_equal(rows, [0, 199, 199, 2])
    np.testing.assert_array_equal(cols, [0, 299, 0, 1])
    m = wall_margin(grid, 600.0, 400.0, 5.0)
    assert m[0, 100] and m[100, 0] and m[199, 100] and m[100, 299]
    assert not m[100, 100]
    assert m[:, 1].all() and not m[3:-3, 2].any()  # column centres x = 1, 3, 5: 5 is not < 5


def test_keep_out_and_fixed_obstacles():
    world = WorldConfig(obstacle_density=0.2)
    grid = Grid.for_world(world)
    X, Y = grid.centers(0, grid.shape[0], 0, grid.shape[1])
    keep_out = (X > 200) & (X < 400)
    wall = rect(100.0, 200.0, 10.0, 300.0)
    obs = generate_obstacles(world, np.random.default_rng(0), keep_out=keep_out, fixed=[wall])
    assert obs[0] == wall
    rand = occupancy(obs[1:], grid)
    assert not (rand & keep_out).any()
    assert abs(occupancy(obs, grid).mean() - 0.2) <= 0.01  # the fixed wall counts towards the density


def test_unreachable_density_names_the_field():
    world = WorldConfig(obstacle_density=0.5)
    grid = Grid.for_world(world)
    X, _ = grid.centers(0, grid.shape[0], 0, grid.shape[1])
    keep_out = X > 150  # only a quarter of the arena may hold obstacles
    with pytest.raises(ValueError, match="world.obstacle_density"):
        generate_obstacles(world, np.random.default_rng(0), keep_out=keep_out, max_tries=300)


def test_density_config_is_validated():
    with pytest.raises(ValueError, match="world.obstacle_density"):
        WorldConfig(obstacle_density=0.7)
    with pytest.raises(ValueError, match="world.obstacle_shapes"):
        WorldConfig(obstacle_shapes=("triangle",))


@pytest.mark.parametrize("inflate", [0.0, 3.5])
def test_compiled_rasteriser_equals_its_numpy_reference(inflate):
    from swarmpqa.config import WorldConfig
    from swarmpqa.world.geometry import random_obstacle, rasterise_reference

    cfg = WorldConfig()
    grid = Grid.for_world(cfg)
    rng = np.random.default_rng(0)
    for _ in range(300):
        ob = random_obstacle(cfg, rng)
        box, mask = rasterise(ob, grid, inflate)
        ref_box, ref = rasterise_reference(ob, grid, inflate)
        assert box == ref_box
        np.testing.assert_array_equal(mask, ref)
