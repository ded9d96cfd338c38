"""Scenario generators: ``(config, rng) -> obstacles`` and ``(config, rng, free space) -> placements``.

A scenario first builds the static map (its fixed structure plus random obstacles at the configured
density), then places starts, goals and headings in free, mutually reachable space. Placement is a
separate call so that an env can keep a map and redraw only the starts (the paper's periods).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmpqa.config import SwarmConfig
from swarmpqa.world.freespace import FreeSpace
from swarmpqa.world.geometry import Obstacle, generate_obstacles


@dataclass(frozen=True)
class Placement:
    starts: np.ndarray  # (n, 2)
    goals: np.ndarray  # (n, 2)
    headings: np.ndarray  # (n,)


class Scenario:
    """Base class: random obstacles, random reachable starts and goals.

    Subclasses override :meth:`structure` (fixed obstacles and a keep-out mask for random clutter)
    and/or :meth:`place`.
    """

    name = "random"

    def structure(self, config: SwarmConfig) -> tuple[list[Obstacle], np.ndarray | None]:
        return [], None

    def obstacles(self, config: SwarmConfig, rng: np.random.Generator) -> list[Obstacle]:
        fixed, keep_out = self.structure(config)
        return generate_obstacles(config.world, rng, keep_out=keep_out, fixed=fixed)

    def place(self, config: SwarmConfig, rng: np.random.Generator, free: FreeSpace,
              start_distance: float | None = None, goals: np.ndarray | None = None) -> Placement:
        """Random goals (or the given ``goals``), then starts about ``start_distance`` from them.

        Points are path-grid cell centres in the largest free component, at least two radii plus
        ``clearance`` apart. Sampling is by rejection against a mask of still-free cells, so placing
        hundreds of robots in a large arena stays cheap.
        """
        n = config.scenario.n_agents
        sampler = _Sampler(free, 2 * config.robot.radius + config.scenario.clearance, rng)
        dist = start_distance if start_distance is not None else config.scenario.start_distance
        if goals is None:
            goals = [sampler.draw(lambda p: True, "goal") for _ in range(n)]
        else:
            goals = [np.asarray(g, float) for g in goals]
            for g in goals:
                sampler.block(g)
        starts = []
        for g in goals:
            if dist is None:
                lo = config.scenario.min_start_goal_distance
                starts.append(sampler.draw(lambda p, g=g, lo=lo: np.hypot(*(p - g)) >= lo, "start", soft=True))
            else:
                starts.append(sampler.ring(g, dist))
        headings = rng.uniform(-np.pi, np.pi, n)
        return Placement(np.array(starts), np.array(goals), headings)


class _Sampler:
    """Draws separated points from the free cells of a :class:`FreeSpace` by rejection."""

    def __init__(self, free: FreeSpace, sep: float, rng: np.random.Generator) -> None:
        self.free, self.sep, self.rng = free, sep, rng
        self.mask = free.main_placeable().copy()  # still-free cells, updated as points are taken
        self.cells = free.main_placeable_cells()  # (F, 2) rows, cols
        if not len(self.cells):
            raise ValueError("no free space to place robots: lower world.obstacle_density")
        cell = free.grid.cell
        self.reach = int(np.ceil(sep / cell))
        off = np.arange(-self.reach, self.reach + 1) * cell
        self.disc = off[:, None] ** 2 + off[None, :] ** 2 < sep**2

    def _xy(self, rc: np.ndarray) -> np.ndarray:
        return (rc[::-1] + 0.5) * self.free.grid.cell

    def _take(self, rc: np.ndarray) -> np.ndarray:
        r, c, k = int(rc[0]), int(rc[1]), self.reach
        h, w = self.mask.shape
        r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, h), max(c - k, 0), min(c + k + 1, w)
        self.mask[r0:r1, c0:c1] &= ~self.disc[r0 - r + k:r1 - r + k, c0 - c + k:c1 - c + k]
        return self._xy(rc)

    def block(self, point: np.ndarray) -> None:
        """Keep the disc around ``point`` (a given goal) free of other placements."""
        self._take(np.array(self.free.grid.index(np.asarray(point, float))))

    def draw(self, pred, what: str, soft: bool = False) -> np.ndarray:
        for _ in range(2000):
            rc = self.cells[int(self.rng.integers(len(self.cells)))]
            if self.mask[rc[0], rc[1]] and pred(self._xy(rc)):
                return self._take(rc)
        left = np.argwhere(self.mask)  # exhaustive fallback, still deterministic
        ok = [rc for rc in left if pred(self._xy(rc))] or (list(left) if soft else [])
        if not ok:
            raise ValueError(f"cannot place every robot's {what} (scenario.n_agents) apart in the free space")
        return self._take(ok[int(self.rng.integers(len(ok)))])

    def ring(self, goal: np.ndarray, dist: float) -> np.ndarray:
        """A free point about ``dist`` from ``goal`` (the nearest achievable distance if none is)."""
        grid = self.free.grid
        tol = max(grid.cell, 0.05 * dist)
        for _ in range(400):
            t = self.rng.uniform(0, 2 * np.pi)
            p = goal + dist * np.array([np.cos(t), np.sin(t)])
            r, c = grid.index(p)
            if self.mask[r, c] and abs(np.hypot(*(self._xy(np.array([r, c])) - goal)) - dist) <= tol:
                return self._take(np.array([r, c]))
        left = np.argwhere(self.mask)
        if not len(left):
            raise ValueError("cannot place every robot's start (scenario.n_agents) apart in the free space")
        gap = np.abs(np.hypot(*((left[:, ::-1] + 0.5) * grid.cell - goal).T) - dist)
        pool = np.flatnonzero(gap <= gap.min() + grid.cell)
        return self._take(left[pool[int(self.rng.integers(len(pool)))]])
