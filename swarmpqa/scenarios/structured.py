"""Scenarios that make robots meet on purpose: circle swap, corridor crossing, doorway.

Each has fixed structure (walls as rectangles) that counts towards the obstacle density and a keep-out
area where no random clutter may fall, so the meeting point stays open. Starts are fixed slots;
``start_distance`` is ignored. Robots alternate between the two sides so that they cross.
"""

from __future__ import annotations

import math

import numpy as np

from swarmpqa import libm
from swarmpqa.config import SwarmConfig
from swarmpqa.scenarios.base import Placement, Scenario
from swarmpqa.world.freespace import FreeSpace
from swarmpqa.world.geometry import Grid, Obstacle, rect


def _slots(x0: float, x1: float, y0: float, y1: float, sep: float) -> np.ndarray:
    """Grid of points spaced ``sep`` inside the box, ordered nearest-the-centre first."""
    xs = np.arange(x0 + sep / 2, x1 - sep / 2 + 1e-9, sep)
    ys = np.arange(y0 + sep / 2, y1 - sep / 2 + 1e-9, sep)
    if not len(xs) or not len(ys):
        return np.zeros((0, 2))
    X, Y = np.meshgrid(xs, ys)
    pts = np.stack([X.ravel(), Y.ravel()], axis=1)
    cy = (y0 + y1) / 2
    return pts[np.argsort(np.abs(pts[:, 1] - cy), kind="stable")]


class _TwoSided(Scenario):
    """Robots start in a left or right zone and go to the other zone."""

    def zones(self, config: SwarmConfig) -> tuple[tuple[float, float, float, float], ...]:
        w, h = config.world.width, config.world.height
        return (0.02 * w, 0.18 * w, 0.2 * h, 0.8 * h), (0.82 * w, 0.98 * w, 0.2 * h, 0.8 * h)

    def place(self, config: SwarmConfig, rng: np.random.Generator, free: FreeSpace,
              start_distance: float | None = None, goals: np.ndarray | None = None) -> Placement:
        n = config.scenario.n_agents
        sep = 2 * config.robot.radius + config.scenario.clearance + 2
        left, right = (_slots(*z, sep) for z in self.zones(config))
        n_left = (n + 1) // 2
        n_right = n - n_left
        if len(left) < n_left or len(right) < max(n_left, n_right):
            raise ValueError(f"scenario.n_agents={n} does not fit the {self.name} start zones")
        starts = np.concatenate([left[:n_left], right[:n_right]])
        goals = np.concatenate([right[:n_left], left[:n_right]])
        order = np.argsort(np.r_[np.arange(n_left) * 2, np.arange(n_right) * 2 + 1])  # interleave sides
        starts, goals = starts[order], goals[order]
        if not free.reachable(starts, goals).all() or not free.passable[free.grid.index(starts)].all():
            raise ValueError(f"{self.name}: random clutter blocked a start or goal (redraw)")
        headings = libm.arctan2(goals[:, 1] - starts[:, 1], goals[:, 0] - starts[:, 0])
        return Placement(starts, goals, headings)

    def _keep_out(self, config: SwarmConfig, boxes: list[tuple[float, float, float, float]]) -> np.ndarray:
        grid = Grid.for_world(config.world)
        X, Y = grid.centers(0, grid.shape[0], 0, grid.shape[1])
        mask = np.zeros(grid.shape, bool)
        for x0, x1, y0, y1 in boxes + list(self.zones(config)):
            mask |= (X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)
        return mask


class CorridorScenario(_TwoSided):
    """A horizontal corridor in the middle; the two groups cross inside it."""

    name = "corridor"

    def structure(self, config: SwarmConfig) -> tuple[list[Obstacle], np.ndarray]:
        w, h = config.world.width, config.world.height
        half = 3 * config.robot.radius + config.scenario.clearance  # corridor fits two robots abreast
        thick = 10.0
        x0, x1 = 0.3 * w, 0.7 * w
        walls = [rect((x0 + x1) / 2, h / 2 + half + thick / 2, x1 - x0, thick),
                 rect((x0 + x1) / 2, h / 2 - half - thick / 2, x1 - x0, thick)]
        lane = (0.2 * w, 0.8 * w, h / 2 - half - 20, h / 2 + half + 20)
        return walls, self._keep_out(config, [lane])


class DoorwayScenario(_TwoSided):
    """A wall across the arena with one door; the two groups pass it in opposite directions."""

    name = "doorway"

    def structure(self, config: SwarmConfig) -> tuple[list[Obstacle], np.ndarray]:
        w, h = config.world.width, config.world.height
        door = 3 * (2 * config.robot.radius)
        thick = 10.0
        seg = (h - door) / 2
        walls = [rect(w / 2, seg / 2, thick, seg), rect(w / 2, h - seg / 2, thick, seg)]
        band = (w / 2 - 60, w / 2 + 60, h / 2 - door / 2 - 30, h / 2 + door / 2 + 30)
        return walls, self._keep_out(config, [band])


class CircleSwapScenario(Scenario):
    """Robots on a ring each head for the antipodal point, so all meet in the middle."""

    name = "circle_swap"

    def ring(self, config: SwarmConfig) -> tuple[float, float, float]:
        w, h = config.world.width, config.world.height
        return w / 2, h / 2, 0.42 * min(w, h)

    def structure(self, config: SwarmConfig) -> tuple[list[Obstacle], np.ndarray]:
        cx, cy, r = self.ring(config)
        grid = Grid.for_world(config.world)
        X, Y = grid.centers(0, grid.shape[0], 0, grid.shape[1])
        reach = r + 2 * config.robot.radius + config.scenario.clearance
        return [], (X - cx) ** 2 + (Y - cy) ** 2 <= reach**2

    def place(self, config: SwarmConfig, rng: np.random.Generator, free: FreeSpace,
              start_distance: float | None = None, goals: np.ndarray | None = None) -> Placement:
        n = config.scenario.n_agents
        cx, cy, r = self.ring(config)
        sep = 2 * config.robot.radius + config.scenario.clearance
        if n * sep > 2 * math.pi * r:
            raise ValueError(f"scenario.n_agents={n} robots do not fit on the circle_swap ring")
        phase = rng.uniform(0, 2 * np.pi)
        ang = phase + 2 * np.pi * np.arange(n) / n
        starts = np.stack([cx + r * np.cos(ang), cy + r * np.sin(ang)], axis=1)
        goals = np.stack([cx - r * np.cos(ang), cy - r * np.sin(ang)], axis=1)
        headings = ang + np.pi
        return Placement(starts, goals, libm.arctan2(np.sin(headings), np.cos(headings)))
