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
              start_distance: float | None = None) -> Placement:
        """Random goals, then starts (about ``start_distance`` from their goal if given)."""
        n = config.scenario.n_agents
        cand = free.cell_centers(free.main_placeable())  # (F, 2)
        if len(cand) == 0:
            raise ValueError("no free space to place robots: lower world.obstacle_density")
        sep = 2 * config.robot.radius + config.scenario.clearance
        dist = start_distance if start_distance is not None else config.scenario.start_distance
        goals = _pick(cand, n, sep, rng, [], "goal")
        starts: list[np.ndarray] = []
        for i in range(n):
            d = np.linalg.norm(cand - goals[i], axis=1)
            ok = _separated(cand, starts + list(goals), sep)
            if dist is None:
                pool = ok & (d >= config.scenario.min_start_goal_distance)
                if not pool.any():
                    pool = ok & (d >= d[ok].max() / 2) if ok.any() else ok
            else:
                tol = max(free.grid.cell, 0.05 * dist)
                pool = ok & (np.abs(d - dist) <= tol)
                if not pool.any() and ok.any():  # nearest achievable distance
                    gap = np.where(ok, np.abs(d - dist), np.inf)
                    pool = gap <= gap.min() + free.grid.cell
            if not pool.any():
                raise ValueError(f"cannot place {n} robots (scenario.n_agents) with clearance "
                                 f"{config.scenario.clearance} in this map")
            idx = np.flatnonzero(pool)
            starts.append(cand[idx[int(rng.integers(len(idx)))]])
        headings = rng.uniform(-np.pi, np.pi, n)
        return Placement(np.array(starts), np.array(goals), headings)


def _separated(cand: np.ndarray, placed: list[np.ndarray], sep: float) -> np.ndarray:
    if not placed:
        return np.ones(len(cand), bool)
    pts = np.asarray(placed)
    d2 = ((cand[:, None, :] - pts[None]) ** 2).sum(-1)
    return (d2 >= sep**2).all(axis=1)


def _pick(cand: np.ndarray, n: int, sep: float, rng: np.random.Generator, placed: list[np.ndarray],
          what: str) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for _ in range(n):
        ok = _separated(cand, placed + out, sep)
        idx = np.flatnonzero(ok)
        if not len(idx):
            raise ValueError(f"cannot place {n} {what}s (scenario.n_agents) apart in the free space")
        out.append(cand[idx[int(rng.integers(len(idx)))]])
    return out
