"""Curriculum starts for the paper reproduction: a start about ``distance`` from a *fixed* goal.

The env's reset option ``start_distance`` places each start that far from the goal the scenario draws;
passing ``goals`` as well replaces the goal afterwards, so the start is no longer that far from the goal
the robot is given (seen with the env of commit 7013d2e: requested and realised distances do not
correlate). :class:`RingStarts` therefore places the start itself, on the env's occupancy grid (a public
accessor): a free cell, at least ``radius + clearance`` from every obstacle cell and the walls, in the
goal's connected free region (so the goal is reachable), whose distance to the goal is within
``max(cell, 5 %)`` of the requested one (the nearest achievable distance when none is). The paper
experiment hands it to ``reset`` as the ``starts`` option and records the realised distance.
"""

from __future__ import annotations

import numpy as np


class RingStarts:
    """Reachable free start cells around goals on one map (built once per map, then cheap per draw)."""

    def __init__(self, occupancy: np.ndarray, cell: float, margin: float) -> None:
        """``occupancy``: ``(rows along y, cols along x)`` bool grid, ``True`` = obstacle; ``cell``: its
        cell size; ``margin``: the free distance a robot centre needs (robot radius + clearance)."""
        from scipy import ndimage

        occ = np.asarray(occupancy, bool)
        if occ.ndim != 2 or cell <= 0 or margin < 0:
            raise ValueError(f"RingStarts needs a 2-D grid, cell > 0, margin >= 0; got {occ.shape}, {cell}, "
                             f"{margin}")
        clear = ndimage.distance_transform_edt(~occ) * cell  # distance to the nearest obstacle cell
        rows, cols = occ.shape
        ys = (np.arange(rows) + 0.5) * cell
        xs = (np.arange(cols) + 0.5) * cell
        wall = np.minimum.outer(np.minimum(ys, rows * cell - ys), np.minimum(xs, cols * cell - xs))
        self.free = (clear > margin) & (wall > margin)  # (rows, cols) where a robot centre fits
        self.labels, _ = ndimage.label(self.free)
        self.cell = float(cell)
        r, c = np.nonzero(self.free)
        self._rc = np.stack([r, c], axis=1)
        self._xy = np.stack([(c + 0.5) * cell, (r + 0.5) * cell], axis=1)  # (F, 2) cell centres

    def component(self, goal: np.ndarray) -> np.ndarray:
        """Bool ``(F,)``: free cells in the same connected region as ``goal`` (all, if the goal's cell
        itself is not free: then the nearest free cell's region)."""
        g = np.asarray(goal, float)
        d2 = np.sum((self._xy - g) ** 2, axis=1)
        nearest = self._rc[int(np.argmin(d2))]
        label = self.labels[nearest[0], nearest[1]]
        return self.labels[self._rc[:, 0], self._rc[:, 1]] == label

    def draw(self, goal: np.ndarray, distance: float, rng: np.random.Generator) -> np.ndarray:
        """A start ``(2,)`` about ``distance`` from ``goal``, reachable from it, drawn with ``rng``."""
        if not self._xy.size:
            raise ValueError("no free cell on this map can hold a robot")
        g = np.asarray(goal, float)
        mine = self.component(g)
        gap = np.abs(np.hypot(*(self._xy - g).T) - float(distance))
        gap = np.where(mine, gap, np.inf)
        tol = max(self.cell, 0.05 * float(distance))
        pool = np.flatnonzero(gap <= tol)
        if not len(pool):
            best = gap.min()
            pool = np.flatnonzero(gap <= best + self.cell)
        return self._xy[pool[int(rng.integers(len(pool)))]].copy()
