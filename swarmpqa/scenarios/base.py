"""Scenario generators: ``(config, rng) -> obstacles`` and ``(config, rng, free space) -> placements``.

A scenario first builds the static map (its fixed structure plus random obstacles at the configured
density), then places starts, goals and headings in free, mutually reachable space. Placement is a
separate call so that an env can keep a map and redraw only the starts (the paper's periods).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmpqa.config import SwarmConfig
from swarmpqa.world import _grid_kernels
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
            goals = [sampler.draw(None, "goal") for _ in range(n)]
        else:
            goals = [np.asarray(g, float) for g in goals]
            for g in goals:
                sampler.block(g)
        starts = []
        lo = config.scenario.min_start_goal_distance
        for g in goals:
            if dist is None:
                gx, gy = float(g[0]), float(g[1])
                starts.append(sampler.draw(lambda x, y, gx=gx, gy=gy: np.hypot(x - gx, y - gy) >= lo, "start",
                                           soft=True))
            else:
                starts.append(sampler.ring(g, dist))
        headings = rng.uniform(-np.pi, np.pi, n)
        return Placement(np.array(starts), np.array(goals), headings)


class _Sampler:
    """Draws separated points from the free cells of a :class:`FreeSpace` by rejection.

    A point is a cell centre ``((col + 0.5) * cell, (row + 0.5) * cell)``; the draws' arithmetic is on
    Python floats (the same IEEE operations as on numpy's), so the points are the same whichever form ran.
    """

    def __init__(self, free: FreeSpace, sep: float, rng: np.random.Generator) -> None:
        self.free, self.sep, self.rng = free, sep, rng
        self.mask = free.main_placeable().copy()  # still-free cells, updated as points are taken
        self.cells = free.main_placeable_cells()  # (F, 2) rows, cols
        if not len(self.cells):
            raise ValueError("no free space to place robots: lower world.obstacle_density")
        cell = self.cell = float(free.grid.cell)
        self.reach = int(np.ceil(sep / cell))
        off = np.arange(-self.reach, self.reach + 1) * cell
        self.disc = off[:, None] ** 2 + off[None, :] ** 2 < sep**2

    def _xy(self, rc: np.ndarray) -> np.ndarray:
        return (rc[::-1] + 0.5) * self.free.grid.cell

    def _take(self, r: int, c: int) -> np.ndarray:
        """Take cell ``(r, c)``: the disc around it leaves the mask; its centre is returned."""
        _grid_kernels.carve(self.mask, self.disc, r, c)
        return np.array([(c + 0.5) * self.cell, (r + 0.5) * self.cell])

    def block(self, point: np.ndarray) -> None:
        """Keep the disc around ``point`` (a given goal) free of other placements."""
        r, c = self.free.grid.index(np.asarray(point, float))
        self._take(int(r), int(c))

    def draw(self, pred, what: str, soft: bool = False) -> np.ndarray:
        """A free cell's centre drawn uniformly from the cells, by rejection, where ``pred(x, y)`` holds
        (``None``: anywhere)."""
        cells, mask, rng, n, cell = self.cells, self.mask, self.rng, len(self.cells), self.cell
        for _ in range(2000):
            r, c = cells[int(rng.integers(n))].tolist()
            if mask[r, c] and (pred is None or pred((c + 0.5) * cell, (r + 0.5) * cell)):
                return self._take(r, c)
        left = np.argwhere(self.mask)  # exhaustive fallback, still deterministic
        ok = [(int(r), int(c)) for r, c in left
              if pred is None or pred((c + 0.5) * cell, (r + 0.5) * cell)] or ([tuple(map(int, rc)) for rc in left]
                                                                              if soft else [])
        if not ok:
            raise ValueError(f"cannot place every robot's {what} (scenario.n_agents) apart in the free space")
        return self._take(*ok[int(self.rng.integers(len(ok)))])

    def ring(self, goal: np.ndarray, dist: float) -> np.ndarray:
        """A free point about ``dist`` from ``goal`` (the nearest achievable distance if none is)."""
        grid = self.free.grid
        tol = max(grid.cell, 0.05 * dist)
        for _ in range(400):
            t = self.rng.uniform(0, 2 * np.pi)
            p = goal + dist * np.array([np.cos(t), np.sin(t)])
            r, c = grid.index(p)
            if self.mask[r, c] and abs(np.hypot(*(self._xy(np.array([r, c])) - goal)) - dist) <= tol:
                return self._take(int(r), int(c))
        left = np.argwhere(self.mask)
        if not len(left):
            raise ValueError("cannot place every robot's start (scenario.n_agents) apart in the free space")
        gap = np.abs(np.hypot(*((left[:, ::-1] + 0.5) * grid.cell - goal).T) - dist)
        pool = np.flatnonzero(gap <= gap.min() + grid.cell)
        return self._take(*(int(v) for v in left[pool[int(self.rng.integers(len(pool)))]]))
