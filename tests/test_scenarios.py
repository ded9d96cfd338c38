"""Scenario generators: maps at the density, starts and goals free, separated and reachable."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpqa import parallel_env
from swarmpqa.config import SCENARIOS, config_from_kwargs
from swarmpqa.scenarios import SCENARIO_TYPES, CircleSwapScenario, make_scenario
from swarmpqa.world import _grid_kernels
from swarmpqa.world.freespace import FreeSpace
from swarmpqa.world.geometry import Grid, occupancy


def _min_pair_distance(p: np.ndarray) -> float:
    if len(p) < 2:
        return np.inf
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    d[np.diag_indices(len(p))] = np.inf
    return float(d.min())


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("n", [1, 8, 16])
@pytest.mark.parametrize("density", [0.1, 0.2])
def test_starts_and_goals_are_free_separated_and_reachable(name, n, density, obstacle_distance, walls):
    env = parallel_env(scenario=name, n_agents=n, obstacle_density=density)
    cfg = env.config
    r, clearance = cfg.robot.radius, cfg.scenario.clearance
    for seed in (0, 1):
        env.reset(seed=seed)
        starts, goals = env.positions.copy(), env.goals.copy()
        assert starts.shape == goals.shape == (n, 2)
        pts = np.concatenate([starts, goals])
        dist = obstacle_distance(env.world.obstacles)(pts) if env.world.obstacles else np.full((2 * n, 1), np.inf)
        # random placements sit on placement cells (radius + clearance clear); structured slots lie in
        # zones kept free of clutter, at least a radius clear (the walls they face are far away)
        margin = r + clearance if name == "random" else r
        assert dist.min() >= margin - 1e-9
        assert walls(pts, cfg.world.width, cfg.world.height).min() >= margin - 1e-9
        assert env.free.passable[env.free.grid.index(pts)].all()
        sep = 2 * r + clearance
        assert _min_pair_distance(starts) >= sep - 1e-9
        assert _min_pair_distance(goals) >= sep - 1e-9
        if name == "random":  # one sampler for both: starts are clear of every goal too
            assert _min_pair_distance(pts) >= sep - 1e-9
        assert env.free.reachable(starts, goals).all()
        paths = [env.free.shortest_path(s, g) for s, g in zip(starts, goals)]
        assert np.isfinite(paths).all()
        # nobody starts on its goal
        assert (np.linalg.norm(goals - starts, axis=1) > cfg.robot.goal_radius).all()
        # the structure counts towards the density
        occ = occupancy(env.world.obstacles, Grid.for_world(cfg.world)).mean()
        assert abs(occ - density) <= 0.01


def test_random_scenario_keeps_the_minimum_start_goal_distance():
    env = parallel_env(n_agents=16, obstacle_density=0.1, min_start_goal_distance=120.0)
    env.reset(seed=0)
    assert (np.linalg.norm(env.goals - env.positions, axis=1) >= 120.0).all()


@pytest.mark.parametrize("dist", [30.0, 100.0, 200.0])
def test_start_distance_option_is_honoured(dist):
    env = parallel_env(n_agents=8, obstacle_density=0.1)
    tol = max(2 * env.config.world.grid_cell, 0.05 * dist)  # one path-grid cell or 5 %
    for seed in (0, 1, 2):
        env.reset(seed=seed, options={"start_distance": dist})
        got = np.linalg.norm(env.goals - env.positions, axis=1)
        assert np.abs(got - dist).max() <= tol, got
    # the config field does the same
    env = parallel_env(n_agents=8, obstacle_density=0.1, start_distance=dist)
    env.reset(seed=3)
    assert np.abs(np.linalg.norm(env.goals - env.positions, axis=1) - dist).max() <= tol


def test_keep_map_redraws_only_starts_and_goals():
    env = parallel_env(n_agents=8, obstacle_density=0.2)
    env.reset(seed=0)
    obstacles, starts = env.world.obstacles, env.positions.copy()
    env.reset(options={"keep_map": True, "start_distance": 60.0})
    assert env.world.obstacles == obstacles
    assert not np.allclose(env.positions, starts)
    assert np.abs(np.linalg.norm(env.goals - env.positions, axis=1) - 60.0).max() <= 4.0


def test_structured_starts_face_their_goals_and_cross_sides():
    for name in ("corridor", "doorway"):
        env = parallel_env(scenario=name, n_agents=8, obstacle_density=0.1)
        env.reset(seed=0)
        s, g = env.positions, env.goals
        bearing = np.arctan2(g[:, 1] - s[:, 1], g[:, 0] - s[:, 0])
        np.testing.assert_allclose(np.cos(env.headings - bearing), 1.0, atol=1e-12)
        left = s[:, 0] < 300
        assert left.sum() == 4 and (left[::2]).all()  # interleaved: even robots on the left
        assert ((g[:, 0] < 300) == ~left).all()


def test_circle_swap_goals_are_antipodal():
    env = parallel_env(scenario="circle_swap", n_agents=12, obstacle_density=0.1)
    env.reset(seed=2)
    cx, cy, r = CircleSwapScenario().ring(env.config)
    np.testing.assert_allclose(env.positions + env.goals, np.tile([2 * cx, 2 * cy], (12, 1)), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(env.positions - [cx, cy], axis=1), r)
    # everybody heads for the centre
    to_centre = np.arctan2(cy - env.positions[:, 1], cx - env.positions[:, 0])
    np.testing.assert_allclose(np.cos(env.headings - to_centre), 1.0, atol=1e-9)


def test_structure_is_fixed_and_clutter_stays_out_of_the_lane():
    for name in ("corridor", "doorway"):
        sc = make_scenario(name)
        cfg = config_from_kwargs(scenario=name, obstacle_density=0.2)
        walls, keep_out = sc.structure(cfg)
        assert len(walls) == 2
        obs = sc.obstacles(cfg, np.random.default_rng(0))
        assert obs[:2] == walls
        clutter = occupancy(obs[2:], Grid.for_world(cfg.world))
        assert not (clutter & keep_out).any()


def test_placement_is_deterministic_per_rng():
    for name in SCENARIOS:
        sc = make_scenario(name)
        cfg = config_from_kwargs(scenario=name, n_agents=8, obstacle_density=0.1)
        obs = sc.obstacles(cfg, np.random.default_rng(1))
        free = FreeSpace(cfg, obs)
        a = sc.place(cfg, np.random.default_rng(5), free)
        b = sc.place(cfg, np.random.default_rng(5), free)
        np.testing.assert_array_equal(a.starts, b.starts)
        np.testing.assert_array_equal(a.goals, b.goals)
        np.testing.assert_array_equal(a.headings, b.headings)


@pytest.mark.parametrize(("name", "n"), [("corridor", 3000), ("doorway", 3000), ("circle_swap", 600)])
def test_too_many_agents_for_a_structured_scenario(name, n):
    # tiny robots, so that the config's free-space bound lets this many through
    cfg = config_from_kwargs(scenario=name, n_agents=n, obstacle_density=0.0, radius=1.0, clearance=0.0,
                             step_length=1.0, goal_radius=2.0)
    sc = make_scenario(name)
    free = FreeSpace(cfg, sc.obstacles(cfg, np.random.default_rng(0)))
    with pytest.raises(ValueError, match="scenario.n_agents"):
        sc.place(cfg, np.random.default_rng(0), free)


def test_unknown_scenario_names_the_field():
    with pytest.raises(ValueError, match="scenario.name"):
        make_scenario("maze")
    assert set(SCENARIO_TYPES) == set(SCENARIOS)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 11), st.integers(0, 7), st.integers(0, 4), st.integers(0, 2**32 - 1))
def test_carving_a_placed_point_clears_the_disc_window_as_numpy_slicing_does(r, c, k, seed):
    """``_grid_kernels.carve`` is ``mask[r0:r1, c0:c1] &= ~disc[window]`` of the disc centred on (r, c), clipped."""
    rng = np.random.default_rng(seed)
    mask = rng.random((12, 8)) < 0.7
    disc = rng.random((2 * k + 1, 2 * k + 1)) < 0.6
    want = mask.copy()
    h, w = mask.shape
    r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, h), max(c - k, 0), min(c + k + 1, w)
    want[r0:r1, c0:c1] &= ~disc[r0 - r + k:r1 - r + k, c0 - c + k:c1 - c + k]
    _grid_kernels.carve(mask, disc, r, c)
    np.testing.assert_array_equal(mask, want)


@pytest.mark.parametrize("options, seeds, digest, fallback", [
    (dict(n_agents=8, obstacle_density=0.2), 20, "7e96bf881d94dfbd", False),
    # a start must lie 120 of the half diagonal's 125 from its goal: the rejection loop runs out and the
    # exhaustive fallback draws
    (dict(n_agents=6, width=200.0, height=150.0, obstacle_density=0.1, min_start_goal_distance=120.0), 10,
     "d69743de21f8861b", True),
])
def test_random_placements_are_pinned(monkeypatch, options, seeds, digest, fallback):
    """The sampler's draws, on a fixed map and generator: a digest of the placements (starts, goals, headings)
    of a few generators -- what a change of the sampler's arithmetic or its draws would change."""
    env = parallel_env(**options)
    env.reset(seed=7 if not fallback else 0)
    batch = env.unwrapped.batch
    exhaustive = []
    argwhere = np.argwhere
    monkeypatch.setattr(np, "argwhere", lambda a: exhaustive.append(1) or argwhere(a))
    got = hashlib.sha256()
    for seed in range(seeds):
        p = batch.scenarios[0].place(batch.world_configs[0], np.random.default_rng(seed), batch.free[0])
        for a in (p.starts, p.goals, p.headings):
            got.update(np.ascontiguousarray(a, np.float64).tobytes())
    assert got.hexdigest()[:16] == digest
    assert bool(exhaustive) == fallback
