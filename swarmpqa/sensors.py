"""Sonar ray casting and neighbour sensing for the whole swarm in one compiled pass.

:class:`SonarModel` casts the ``n_rays`` rays of every observing robot against the walls (analytic), the
static obstacles near it (a bucket grid built once per map by :class:`StaticGeometry`) and the other
robots near it (a bucket grid rebuilt each step), and finds the ``k`` nearest robots within
``neighbor_range`` in the same pass (see :mod:`swarmpqa._kernels`). Readings are rim-to-hit distances
(0 = touching) capped at ``max_range``. Robots outside the physics world (finished) are not seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmpqa import _kernels
from swarmpqa.config import SwarmConfig
from swarmpqa.world.geometry import Obstacle

BUCKET_CELL = 25.0


@dataclass
class Readings:
    """What the observing robots sense this step (row k belongs to ``observers[k]``)."""

    observers: np.ndarray  # (m,) robot indices
    ranges: np.ndarray  # (m, R) rim-to-hit distance, <= max_range
    kinds: np.ndarray  # (m, R) HIT_* codes
    hit_ids: np.ndarray  # (m, R) obstacle / robot / wall index hit, -1 for nothing
    nb_index: np.ndarray  # (m, k) neighbour robot indices nearest first, -1 where empty
    nb_dist: np.ndarray  # (m, k) centre-to-centre distances, inf where empty
    clearance: np.ndarray | None = None  # (m,) rim gap to the nearest wall/obstacle, capped


class StaticGeometry:
    """Obstacle outlines flattened into edge arrays plus a bucket grid, built once per map."""

    def __init__(self, obstacles: list[Obstacle], config: SwarmConfig) -> None:
        n = len(obstacles)
        self.cx = np.array([o.center[0] for o in obstacles], float)
        self.cy = np.array([o.center[1] for o in obstacles], float)
        self.rad = np.array([o.radius for o in obstacles], float)
        self.is_circle = np.array([o.vertices is None for o in obstacles], bool)
        e0, e1, a, e = np.zeros(n, np.int64), np.zeros(n, np.int64), [], []
        count = 0
        for j, o in enumerate(obstacles):
            e0[j] = count
            if o.vertices is not None:
                v = np.asarray(o.vertices, float)
                a.append(v)
                e.append(np.roll(v, -1, axis=0) - v)
                count += len(v)
            e1[j] = count
        a_arr = np.concatenate(a) if a else np.zeros((0, 2))
        e_arr = np.concatenate(e) if e else np.zeros((0, 2))
        self.e0, self.e1 = e0, e1
        self.ax, self.ay = np.ascontiguousarray(a_arr[:, 0]), np.ascontiguousarray(a_arr[:, 1])
        self.ex, self.ey = np.ascontiguousarray(e_arr[:, 0]), np.ascontiguousarray(e_arr[:, 1])
        w = config.world
        self.cell = BUCKET_CELL
        self.nx = int(w.width / self.cell) + 1
        self.ny = int(w.height / self.cell) + 1
        reach = config.robot.radius + config.sensors.max_range
        self.start, self.items = _kernels.bucket_obstacles(self.cx, self.cy, self.rad, reach, self.cell,
                                                           self.nx, self.ny)


class SonarModel:
    """The sonar ring plus k-nearest-neighbour sensing, configured by ``config.sensors``."""

    def __init__(self, config: SwarmConfig) -> None:
        self.config = config
        s = config.sensors
        self.ray_angles = np.asarray(s.ray_angles, float)
        self.k = s.k_neighbors
        # clearance only matters up to a few steps (it decides whether a step can touch anything)
        self.clearance_cap = 4.0 * config.robot.step_length

    def sense(self, geometry: StaticGeometry, positions: np.ndarray, headings: np.ndarray,
              in_space: np.ndarray, observers: np.ndarray) -> Readings:
        """Cast every observer's rays; robots ``in_space`` are obstacles to each other."""
        cfg = self.config
        m, n_rays = len(observers), len(self.ray_angles)
        ranges = np.empty((m, n_rays))
        kinds = np.empty((m, n_rays), np.int64)
        ids = np.empty((m, n_rays), np.int64)
        nb_idx = np.empty((m, self.k), np.int64)
        nb_dist = np.empty((m, self.k))
        g = geometry
        _kernels.cast(positions, headings, in_space, np.asarray(observers, np.int64), self.ray_angles,
                      cfg.robot.radius, cfg.sensors.max_range, cfg.world.width, cfg.world.height, self.k,
                      cfg.sensors.neighbor_range, g.start, g.items, g.cell, g.nx, g.ny, g.cx, g.cy, g.rad,
                      g.is_circle, g.e0, g.e1, g.ax, g.ay, g.ex, g.ey, ranges, kinds, ids, nb_idx, nb_dist)
        clearance = np.empty(m)
        _kernels.static_clearance(positions, np.asarray(observers, np.int64), cfg.robot.radius, cfg.world.width,
                                  cfg.world.height, self.clearance_cap, g.start, g.items, g.cell, g.nx, g.ny, g.cx,
                                  g.cy, g.rad, g.is_circle, g.e0, g.e1, g.ax, g.ay, g.ex, g.ey, clearance)
        return Readings(observers, ranges, kinds, ids, nb_idx, nb_dist, clearance)
