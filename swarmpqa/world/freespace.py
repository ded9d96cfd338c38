"""Free space on a coarse path grid: where robots may be placed, what is reachable, shortest paths.

Built once per map. A path cell is *passable* when its centre is at least one robot radius from every
obstacle and wall (the robot centre's configuration space); it is a *placement* cell when that margin
is ``radius + clearance``. Reachability is connectivity of passable cells (4-neighbour, so no diagonal
squeeze between corners), and shortest paths are Dijkstra distances on the 8-connected passable grid
(diagonals only where both side cells are passable), so they overestimate the true geodesic by at most
~8 % plus one cell.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from typing import Any

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from swarmpqa.config import SwarmConfig
from swarmpqa.world import _grid_kernels
from swarmpqa.world.geometry import Grid, Obstacle, occupancy, wall_margin


class FreeSpace:
    """Passable / placement masks, connected components and cached shortest-path fields.

    The distance fields (one Dijkstra run per goal cell, 120 kB each on the default arena) are kept in
    a least-recently-used cache of at most ``FIELD_CACHE_BYTES``: a map kept over many episodes with
    random goals (``keep_map``) would otherwise hold one field per goal cell ever asked for, up to
    1.8 GB on the default arena.
    """

    FIELD_CACHE_BYTES = 512 * 2**20
    PATH_CACHE_SIZE = 2**16  # (start cell, goal cell) lengths kept: a study's evaluations fly the same tasks again

    def __init__(self, config: SwarmConfig, obstacles: list[Obstacle], geometry: Any = None) -> None:
        """``geometry``: the map's :class:`swarmpqa.sensors.StaticGeometry` when the caller has it (its
        packed outlines rasterise in one kernel call; the masks are the same)."""
        w = config.world
        self.grid = Grid(2 * w.grid_cell, (math.ceil(w.height / (2 * w.grid_cell)),
                                           math.ceil(w.width / (2 * w.grid_cell))))
        r = config.robot.radius
        margin = r + config.scenario.clearance
        if geometry is None:
            def occupied(inflate: float) -> np.ndarray:
                return occupancy(obstacles, self.grid, inflate=inflate)
        else:
            def occupied(inflate: float) -> np.ndarray:
                g = geometry
                return _grid_kernels.occupancy_packed(g.cx, g.cy, g.rad, g.e0, g.e1, g.ax, g.ay, float(inflate),
                                                 float(self.grid.cell), *self.grid.shape)
        self.passable = ~(occupied(r) | wall_margin(self.grid, w.width, w.height, r))
        self.placeable = self.passable & ~(occupied(margin) | wall_margin(self.grid, w.width, w.height, margin))
        self.labels, n = ndimage.label(self.passable)
        sizes = np.bincount(self.labels.ravel(), minlength=n + 1)
        sizes[0] = 0
        self.main_label = int(sizes.argmax()) if n else 0
        for mask in (self.passable, self.placeable, self.labels):  # read-only: the caches below rest on them
            mask.flags.writeable = False
        self._graph = None
        self._fields: OrderedDict[int, np.ndarray] = OrderedDict()
        self._paths: dict[tuple[int, int, int, int], float] = {}
        self._main_mask: np.ndarray | None = None
        self._main_cells: np.ndarray | None = None
        self._main_centers: np.ndarray | None = None
        self._main_columns: np.ndarray | None = None

    # ------------------------------------------------------------------ placement
    def cell_centers(self, mask: np.ndarray) -> np.ndarray:
        """World coordinates (k, 2) of the centres of the True cells of ``mask``."""
        rows, cols = np.nonzero(mask)
        return np.stack([(cols + 0.5) * self.grid.cell, (rows + 0.5) * self.grid.cell], axis=1)

    def main_placeable(self) -> np.ndarray:
        """Placement cells in the largest connected component (all mutually reachable); read-only, formed
        once per map (every placement starts from it)."""
        if self._main_mask is None:
            self._main_mask = self.placeable & (self.labels == self.main_label)
            self._main_mask.flags.writeable = False
        return self._main_mask

    def main_placeable_cells(self) -> np.ndarray:
        """``np.argwhere`` of :meth:`main_placeable`: its cells' (row, col), row-major; read-only, once per map."""
        if self._main_cells is None:
            self._main_cells = np.argwhere(self.main_placeable())
            self._main_cells.flags.writeable = False
        return self._main_cells

    def main_placeable_centers(self) -> np.ndarray:
        """:meth:`cell_centers` of :meth:`main_placeable` (read-only), formed once per map: every lifelong
        goal is drawn from them."""
        if self._main_centers is None:
            self._main_centers = self.cell_centers(self.main_placeable())
            self._main_centers.flags.writeable = False
        return self._main_centers

    def distances_to_main_placeable(self, xy: np.ndarray) -> np.ndarray:
        """Euclidean distances from the point ``xy`` to every :meth:`main_placeable_centers` row: the numbers
        of ``np.linalg.norm(centers - xy, axis=1)`` (the same products, sum and root), over contiguous
        coordinate columns formed once per map."""
        if self._main_columns is None:
            self._main_columns = np.ascontiguousarray(self.main_placeable_centers().T)
        xs, ys = self._main_columns
        dx, dy = xs - xy[0], ys - xy[1]
        return np.sqrt(dx * dx + dy * dy)

    def _cell(self, xy) -> tuple[int, int]:
        """``grid.index`` of one finite point in plain arithmetic (the same division and truncation)."""
        cell, (h, w) = self.grid.cell, self.grid.shape
        return min(max(int(float(xy[1]) / cell), 0), h - 1), min(max(int(float(xy[0]) / cell), 0), w - 1)

    def label_at(self, xy: np.ndarray) -> np.ndarray:
        rows, cols = self.grid.index(xy)
        return self.labels[rows, cols]

    def reachable(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each point of ``a`` (..., 2) can reach the matching point of ``b``."""
        la, lb = self.label_at(a), self.label_at(b)
        return (la > 0) & (la == lb)

    # ------------------------------------------------------------------ shortest paths
    def _build_graph(self) -> None:
        h, w = self.passable.shape
        ids = np.arange(h * w).reshape(h, w)
        p = self.passable
        rows, cols, wts = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            src = p[max(0, -dr):h - max(0, dr), max(0, -dc):w - max(0, dc)]
            r0, c0 = max(0, -dr), max(0, -dc)
            dst = p[r0 + dr:r0 + dr + src.shape[0], c0 + dc:c0 + dc + src.shape[1]]
            ok = src & dst
            if dr and dc:  # diagonal: both side cells must be free too
                side1 = p[r0 + dr:r0 + dr + src.shape[0], c0:c0 + src.shape[1]]
                side2 = p[r0:r0 + src.shape[0], c0 + dc:c0 + dc + src.shape[1]]
                ok &= side1 & side2
            a = ids[r0:r0 + src.shape[0], c0:c0 + src.shape[1]][ok]
            b = ids[r0 + dr:r0 + dr + src.shape[0], c0 + dc:c0 + dc + src.shape[1]][ok]
            rows.append(a)
            cols.append(b)
            wts.append(np.full(len(a), math.hypot(dr, dc) * self.grid.cell))
        r, c, wt = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
        self._graph = coo_matrix((wt, (r, c)), shape=(h * w, h * w)).tocsr()

    def distance_field(self, goal: np.ndarray) -> np.ndarray:
        """Path-grid distances to ``goal`` (inf where unreachable); cached per goal cell."""
        rows, cols = self.grid.index(np.asarray(goal, float))
        key = int(rows) * self.passable.shape[1] + int(cols)
        field = self._fields.get(key)
        if field is None:
            if self._graph is None:
                self._build_graph()
            field = dijkstra(self._graph, directed=False, indices=key).reshape(self.passable.shape)
            self._fields[key] = field
            if len(self._fields) * field.nbytes > self.FIELD_CACHE_BYTES and len(self._fields) > 1:
                self._fields.popitem(last=False)
        else:
            self._fields.move_to_end(key)
        return field

    def shortest_path(self, start: np.ndarray, goal: np.ndarray) -> float:
        """Shortest collision-free centre path length from ``start`` to ``goal`` (nan if none).

        A* (compiled) on the same 8-connected passable grid as :meth:`distance_field`, so one query
        explores only the cells near the straight line instead of the whole map; a cached distance
        field is used when one exists for this goal, and a query's answer is kept for its (start cell,
        goal cell) pair (the grid path depends only on the cells).
        """
        (rs, cs), (rg, cg) = self._cell(start), self._cell(goal)  # = grid.index of each point
        label = self.labels[rs, cs]
        if not (label > 0 and label == self.labels[rg, cg]):  # = reachable(start, goal)
            return float("nan")
        key = rg * self.passable.shape[1] + cg
        if key in self._fields:
            d = float(self._fields[key][rs, cs])
        else:
            cells = (rs, cs, rg, cg)
            d = self._paths.get(cells)
            if d is None:
                d = float(_grid_kernels.astar(self.passable, rs, cs, rg, cg, self.grid.cell))
                if len(self._paths) >= self.PATH_CACHE_SIZE:
                    del self._paths[next(iter(self._paths))]  # the oldest entry
                self._paths[cells] = d
        return d if math.isfinite(d) else float("nan")


class FreeSpaces:
    """The free spaces of the maps a batch of worlds has drawn, one per map, kept for the worlds that draw
    the same map again: worlds on one map (a study's methods fly the same seeds' maps; a run's training and
    evaluation worlds share one) then share one :class:`FreeSpace`, its shortest paths and distance fields
    included, instead of building it and answering every query once per world. A free space is a function
    of the map's outlines and the config fields it reads, so a shared one answers as a new one would.

    At most ``size`` maps are kept, least recently drawn dropped first (a world keeps its own map's free
    space however long it flies).
    """

    def __init__(self, size: int) -> None:
        if size < 1:
            raise ValueError(f"size must be at least 1, got {size!r}")
        self.size = size
        self._kept: OrderedDict[bytes, FreeSpace] = OrderedDict()

    @staticmethod
    def key(config: SwarmConfig, geometry: Any) -> bytes:
        """What a map's free space depends on: the outline arrays of its
        :class:`swarmpqa.sensors.StaticGeometry` and the arena, cell, radius and clearance of ``config``."""
        w = config.world
        h = hashlib.blake2b(digest_size=20)
        h.update(np.array([w.width, w.height, w.grid_cell, config.robot.radius, config.scenario.clearance],
                          float).tobytes())
        for a in (geometry.cx, geometry.cy, geometry.rad, geometry.e0, geometry.e1, geometry.ax, geometry.ay):
            h.update(np.int64(a.shape[0]).tobytes())
            h.update(np.ascontiguousarray(a).tobytes())
        return h.digest()

    def get(self, config: SwarmConfig, obstacles: list[Obstacle], geometry: Any) -> FreeSpace:
        """The free space of the map ``obstacles`` (packed in ``geometry``): a kept one, or a new one."""
        key = self.key(config, geometry)
        free = self._kept.get(key)
        if free is None:
            free = self._kept[key] = FreeSpace(config, obstacles, geometry)
            if len(self._kept) > self.size:
                self._kept.popitem(last=False)
        else:
            self._kept.move_to_end(key)
        return free

    def __len__(self) -> int:
        return len(self._kept)
