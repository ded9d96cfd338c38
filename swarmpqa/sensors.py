"""Sonar ray casting and neighbour sensing for the whole swarm in one compiled pass.

:class:`SonarModel` casts the ``n_rays`` rays of every observing robot against the walls (analytic), the
static obstacles near it (a bucket grid built once per map by :class:`StaticGeometry`) and the other
robots near it (a bucket grid rebuilt each step), and finds the ``k`` nearest robots within
``neighbor_range`` in the same pass (see :mod:`swarmpqa._kernels`). Readings are rim-to-hit distances
(0 = touching) capped at ``max_range``. Robots outside the physics world (finished) are not seen.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from swarmpqa import _kernels
from swarmpqa.config import SwarmConfig
from swarmpqa.world.geometry import Obstacle

BUCKET_CELL = 25.0


@dataclass
class Readings:
    """What the observing robots sense this step (row k belongs to ``observers[k]``)."""

    observers: np.ndarray  # (m,) robot indices (batch slots in a batch of worlds)
    ranges: np.ndarray  # (m, R) rim-to-hit distance, <= max_range
    kinds: np.ndarray  # (m, R) HIT_* codes
    hit_ids: np.ndarray  # (m, R) obstacle / robot / wall index hit, -1 for nothing
    nb_index: np.ndarray  # (m, k) neighbour robot indices (slots) nearest first, -1 where empty
    nb_dist: np.ndarray  # (m, k) centre-to-centre distances, inf where empty
    clearance: np.ndarray | None = None  # (m,) rim gap to the nearest wall/obstacle, capped


class Geometry(NamedTuple):
    """The static geometry of a batch of worlds, one row per world (what the sonar kernel reads).

    An obstacle's fields lie together in one row of ``obstacles`` (columns :data:`swarmpqa._kernels.OB_X` ...
    ``OB_E1``: centre, bounding radius, 1.0 for a circle, its edges' range as floats) and an edge's in one row
    of ``edges`` (``ED_AX`` ... ``ED_EY``: start point and edge vector), so a ray test reads one cache line an
    obstacle where a column per field would read one line per field (``BENCHMARKS.md``). Rows are padded to a
    common capacity; indices stored in ``items`` (obstacles) and the edge ranges are local to the row's world.
    """

    start: np.ndarray  # (E, cells + 1) int32 CSR offsets of the obstacle bucket grid
    items: np.ndarray  # (E, cap_items) int32 obstacle index per bucket entry
    obstacles: np.ndarray  # (E, cap_obstacles, OB_COLUMNS) float64
    edges: np.ndarray  # (E, cap_edges, ED_COLUMNS) float64


class SonarParams(NamedTuple):
    """The constants of the sonar kernel (built once per config)."""

    ray_angles: np.ndarray  # (R,) radians relative to the heading
    radius: float
    max_range: float
    width: float
    height: float
    k: int
    nb_range: float
    ob_cell: float
    ob_nx: int
    ob_ny: int
    clearance_cap: float


class StaticGeometry:
    """Obstacle outlines flattened into edge arrays plus a bucket grid, built once per map."""

    def __init__(self, obstacles: list[Obstacle], config: SwarmConfig) -> None:
        n = len(obstacles)
        self.cx = np.array([o.center[0] for o in obstacles], float)
        self.cy = np.array([o.center[1] for o in obstacles], float)
        self.rad = np.array([o.radius for o in obstacles], float)
        self.is_circle = np.array([o.vertices is None for o in obstacles], bool)
        e0, e1, verts, nxt = [0] * n, [0] * n, [], []
        count = 0
        for j, o in enumerate(obstacles):
            e0[j] = count
            if o.vertices is not None:
                k = len(o.vertices)
                verts.extend(o.vertices)
                nxt.extend(range(count + 1, count + k))  # each vertex's successor on the closed outline
                nxt.append(count)
                count += k
            e1[j] = count
        e0, e1 = np.array(e0, np.int64), np.array(e1, np.int64)
        a_arr = np.array(verts, float).reshape(-1, 2)
        e_arr = a_arr[np.array(nxt, np.int64)] - a_arr  # edge vectors, = np.roll(v, -1, axis=0) - v per outline
        self.e0, self.e1 = e0, e1
        self.ax, self.ay = np.ascontiguousarray(a_arr[:, 0]), np.ascontiguousarray(a_arr[:, 1])
        self.ex, self.ey = np.ascontiguousarray(e_arr[:, 0]), np.ascontiguousarray(e_arr[:, 1])
        self.cell, self.nx, self.ny = bucket_grid(config)
        reach = config.robot.radius + config.sensors.max_range
        self.start, self.items = _kernels.bucket_obstacles(self.cx, self.cy, self.rad, reach, self.cell,
                                                           self.nx, self.ny)
        self.obstacles = np.zeros((n, _kernels.OB_COLUMNS))
        for col, values in ((_kernels.OB_X, self.cx), (_kernels.OB_Y, self.cy), (_kernels.OB_RADIUS, self.rad),
                            (_kernels.OB_CIRCLE, self.is_circle), (_kernels.OB_E0, e0), (_kernels.OB_E1, e1)):
            self.obstacles[:, col] = values
        self.edges = np.stack([self.ax, self.ay, self.ex, self.ey], axis=1)  # ED_AX, ED_AY, ED_EX, ED_EY

    def columns(self) -> dict[str, np.ndarray]:
        """The arrays under their :class:`Geometry` names."""
        return {"start": self.start, "items": self.items, "obstacles": self.obstacles, "edges": self.edges}

    def as_batch(self) -> Geometry:
        """This one map as a one-row :class:`Geometry` (views, no copy)."""
        return Geometry(**{k: v[None] for k, v in self.columns().items()})


def bucket_grid(config: SwarmConfig) -> tuple[float, int, int]:
    """Cell size and shape of the static-obstacle bucket grid of ``config``'s arena."""
    w = config.world
    return BUCKET_CELL, int(w.width / BUCKET_CELL) + 1, int(w.height / BUCKET_CELL) + 1


class GeometryBank:
    """The static geometry of ``num_worlds`` maps as one padded :class:`Geometry`, updated per world.

    :meth:`set` writes one world's :class:`StaticGeometry` into its row; columns grow (doubling) when a
    map needs more room than any before, so a batch that resets worlds every step copies only their rows.
    """

    def __init__(self, num_worlds: int, config: SwarmConfig) -> None:
        cell, nx, ny = bucket_grid(config)
        self.num_worlds = num_worlds
        self.start = np.zeros((num_worlds, nx * ny + 1), np.int32)
        self._cols: dict[str, np.ndarray] = {"items": np.zeros((num_worlds, 0), np.int32),
                                             "obstacles": np.zeros((num_worlds, 0, _kernels.OB_COLUMNS)),
                                             "edges": np.zeros((num_worlds, 0, _kernels.ED_COLUMNS))}
        self.geometry = self._pack()

    def _pack(self) -> Geometry:
        return Geometry(start=self.start, **self._cols)

    def set(self, world: int, geometry: StaticGeometry) -> None:
        cols = geometry.columns()
        self.start[world] = cols.pop("start")
        for name, values in cols.items():
            arr = self._cols[name]
            if len(values) > arr.shape[1]:
                grown = np.zeros((self.num_worlds, max(len(values), 2 * arr.shape[1]), *arr.shape[2:]), arr.dtype)
                grown[:, :arr.shape[1]] = arr
                self._cols[name] = arr = grown
                self.geometry = self._pack()
            arr[world, :len(values)] = values


class SonarModel:
    """The sonar ring plus k-nearest-neighbour sensing, configured by ``config.sensors``."""

    def __init__(self, config: SwarmConfig) -> None:
        self.config = config
        s = config.sensors
        self.ray_angles = np.asarray(s.ray_angles, float)
        self.k = s.k_neighbors
        # clearance only matters up to a few steps (it decides whether a step can touch anything)
        self.clearance_cap = 4.0 * config.robot.step_length
        cell, nx, ny = bucket_grid(config)
        self.params = SonarParams(self.ray_angles, float(config.robot.radius), float(s.max_range),
                                  float(config.world.width), float(config.world.height), int(self.k),
                                  float(s.neighbor_range), float(cell), int(nx), int(ny), float(self.clearance_cap))

    def sense(self, geometry: StaticGeometry, positions: np.ndarray, headings: np.ndarray,
              in_space: np.ndarray, observers: np.ndarray) -> Readings:
        """Cast every observer's rays in one world; robots ``in_space`` are obstacles to each other."""
        observers = np.asarray(observers, np.int64)  # one world: any order
        return self.sense_batch(geometry.as_batch(), positions, headings, in_space, observers, len(positions))

    def sense_batch(self, geometry: Geometry, positions: np.ndarray, headings: np.ndarray, in_space: np.ndarray,
                    observers: np.ndarray, n_per_world: int) -> Readings:
        """:meth:`sense` for a batch of worlds in one kernel call.

        ``positions`` (E*n, 2), ``headings`` and ``in_space`` (E*n,) are flat over slots (slot = world * n
        + robot, ``n = n_per_world``); ``observers`` are slots grouped by world (ascending); ``geometry``
        has one row per world.
        """
        m, n_rays = len(observers), len(self.ray_angles)
        ranges = np.empty((m, n_rays))
        kinds = np.empty((m, n_rays), np.int64)
        ids = np.empty((m, n_rays), np.int64)
        nb_idx = np.empty((m, self.k), np.int64)
        nb_dist = np.empty((m, self.k))
        clearance = np.empty(m)
        _kernels.cast(positions, headings, in_space, observers, n_per_world, tuple(geometry), tuple(self.params),
                      (ranges, kinds, ids, nb_idx, nb_dist, clearance))  # records as plain tuples (SonarOut)
        return Readings(observers, ranges, kinds, ids, nb_idx, nb_dist, clearance)
