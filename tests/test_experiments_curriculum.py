"""Tests of experiments.curriculum.RingStarts: distance, clearance, reachability, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.curriculum import RingStarts

CELL = 2.0


def _grid_with_wall() -> np.ndarray:
    """A 100 x 150 cell arena (200 x 300 units) split by a full-height wall at x = 150 units."""
    occ = np.zeros((100, 150), bool)
    occ[:, 74:76] = True
    return occ


def test_start_lies_at_the_distance_clear_of_obstacles():
    occ = np.zeros((100, 150), bool)
    occ[40:60, 60:80] = True  # a block in the middle
    ring = RingStarts(occ, CELL, margin=9.0)
    goal = np.array([40.0, 100.0])
    rng = np.random.default_rng(0)
    for d in (20.0, 60.0, 100.0):
        for _ in range(20):
            s = ring.draw(goal, d, rng)
            assert abs(np.hypot(*(s - goal)) - d) <= max(CELL, 0.05 * d) + 1e-9
            r, c = int(s[1] // CELL), int(s[0] // CELL)
            assert ring.free[r, c]
            block = np.array([[x, y] for y in range(80, 120) for x in range(120, 160)], float)
            assert np.min(np.hypot(*(block - s).T)) > 9.0 - CELL  # clear of the block
            assert 9.0 < s[0] < 300 - 9.0 and 9.0 < s[1] < 200 - 9.0  # clear of the walls


def test_start_stays_in_the_goals_region():
    ring = RingStarts(_grid_with_wall(), CELL, margin=5.0)
    goal = np.array([50.0, 100.0])  # left of the wall
    rng = np.random.default_rng(1)
    starts = np.array([ring.draw(goal, 120.0, rng) for _ in range(30)])
    assert np.all(starts[:, 0] < 148.0)  # never behind the wall, although 120 units would reach there


def test_unreachable_distance_gives_the_nearest_achievable():
    ring = RingStarts(np.zeros((50, 50), bool), CELL, margin=5.0)
    goal = np.array([50.0, 50.0])
    s = ring.draw(goal, 1000.0, np.random.default_rng(2))
    corner = np.hypot(50 - 5, 50 - 5)
    assert np.hypot(*(s - goal)) >= corner - 3 * CELL  # within a cell or two of the farthest free cell


def test_same_rng_same_start_and_bad_input():
    ring = RingStarts(np.zeros((50, 50), bool), CELL, margin=5.0)
    a = ring.draw(np.array([30.0, 30.0]), 40.0, np.random.default_rng(7))
    b = ring.draw(np.array([30.0, 30.0]), 40.0, np.random.default_rng(7))
    assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="2-D grid"):
        RingStarts(np.zeros(5, bool), CELL, 1.0)
