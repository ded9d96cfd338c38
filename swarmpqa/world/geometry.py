"""Static obstacle geometry: shapes, random generation at a target density, occupancy rasterisation.

Obstacles are immutable :class:`Obstacle` records (convex polygons or circles in world coordinates).
The same records feed the pymunk space, the batched ray caster and the occupancy grid, so the three
always agree.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from swarmpqa.config import WorldConfig
from swarmpqa.world import _grid_kernels

_NO_VERTICES = np.zeros(0)


@dataclass(frozen=True)
class Obstacle:
    """One static obstacle.

    ``kind`` is ``"rect"``, ``"circle"`` or ``"polygon"``; ``center`` its centroid; ``radius`` the
    bounding radius (the true radius for circles); ``vertices`` the counter-clockwise convex outline
    (``None`` for circles).
    """

    kind: str
    center: tuple[float, float]
    radius: float
    vertices: tuple[tuple[float, float], ...] | None = None

    def as_polygon(self, n: int = 16) -> np.ndarray:
        """The outline as an ``(m, 2)`` CCW array; circles become inscribed-free ``n``-gons."""
        if self.vertices is not None:
            return np.asarray(self.vertices, dtype=float)
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        # circumscribe the circle so the polygon never under-approximates it
        r = self.radius / math.cos(math.pi / n)
        return np.stack([self.center[0] + r * np.cos(t), self.center[1] + r * np.sin(t)], axis=1)


def rect(cx: float, cy: float, w: float, h: float, angle: float = 0.0) -> Obstacle:
    """A ``w`` x ``h`` rectangle centred at (cx, cy), rotated by ``angle`` radians."""
    c, s = math.cos(angle), math.sin(angle)
    pts = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    verts = tuple((cx + c * x - s * y, cy + s * x + c * y) for x, y in pts)
    return Obstacle("rect", (cx, cy), math.hypot(w, h) / 2, verts)


def circle(cx: float, cy: float, r: float) -> Obstacle:
    return Obstacle("circle", (cx, cy), r, None)


def polygon(cx: float, cy: float, r: float, rng: np.random.Generator, n_min: int = 5, n_max: int = 7) -> Obstacle:
    """A random convex polygon with vertices on a circle of radius ``r`` (convex by construction)."""
    n = int(rng.integers(n_min, n_max + 1))
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    # keep gaps below pi so the centre stays inside and the outline convex with non-trivial area
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    if gaps.max() >= np.pi * 0.9:
        ang = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, 2 * np.pi)
    verts = tuple((cx + r * math.cos(a), cy + r * math.sin(a)) for a in ang)
    return Obstacle("polygon", (cx, cy), r, verts)


def random_obstacle(config: WorldConfig, rng: np.random.Generator, shape: str | None = None) -> Obstacle:
    """One obstacle of random shape, size, orientation and place inside the arena."""
    lo, hi = config.obstacle_size
    shape = shape or config.obstacle_shapes[int(rng.integers(len(config.obstacle_shapes)))]
    cx, cy = rng.uniform(0, config.width), rng.uniform(0, config.height)
    if shape == "circle":
        return circle(cx, cy, rng.uniform(lo, hi) / 2)
    if shape == "rect":
        return rect(cx, cy, rng.uniform(lo, hi), rng.uniform(lo, hi), rng.uniform(0, np.pi))
    return polygon(cx, cy, rng.uniform(lo, hi) / 2, rng)


# ---------------------------------------------------------------------------------------- grids
@dataclass(frozen=True)
class Grid:
    """A regular grid over the arena; cell (i, j) has centre ``((j + .5) * cell, (i + .5) * cell)``."""

    cell: float
    shape: tuple[int, int]  # (rows along y, cols along x)

    @classmethod
    def for_world(cls, config: WorldConfig) -> Grid:
        return cls(config.grid_cell, (math.ceil(config.height / config.grid_cell),
                                      math.ceil(config.width / config.grid_cell)))

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row and column of the cells holding the points ``xy`` (shape (..., 2)), clipped."""
        xy = np.asarray(xy, dtype=float)
        rows = np.clip((xy[..., 1] / self.cell).astype(int), 0, self.shape[0] - 1)
        cols = np.clip((xy[..., 0] / self.cell).astype(int), 0, self.shape[1] - 1)
        return rows, cols

    def centers(self, r0: int, r1: int, c0: int, c1: int) -> tuple[np.ndarray, np.ndarray]:
        ys = (np.arange(r0, r1) + 0.5) * self.cell
        xs = (np.arange(c0, c1) + 0.5) * self.cell
        return np.meshgrid(xs, ys)


def _bbox(obstacle: Obstacle, grid: Grid, inflate: float) -> tuple[tuple[int, int, int, int], tuple[float, ...]]:
    """Grid rows/cols spanned by the obstacle grown by ``inflate``, and its centre and reach."""
    cx, cy = obstacle.center
    reach = obstacle.radius + inflate
    r0 = max(int((cy - reach) / grid.cell), 0)
    r1 = min(int((cy + reach) / grid.cell) + 1, grid.shape[0])
    c0 = max(int((cx - reach) / grid.cell), 0)
    c1 = min(int((cx + reach) / grid.cell) + 1, grid.shape[1])
    return (r0, r1, c0, c1), (cx, cy, reach)


def rasterise(obstacle: Obstacle, grid: Grid, inflate: float = 0.0) -> tuple[tuple[int, int, int, int], np.ndarray]:
    """Cells whose centre lies in the obstacle grown by ``inflate``: (bbox rows/cols, bool mask)."""
    (r0, r1, c0, c1), (cx, cy, reach) = _bbox(obstacle, grid, inflate)
    if r0 >= r1 or c0 >= c1:
        return (0, 0, 0, 0), np.zeros((0, 0), bool)
    if obstacle.vertices is None:
        vx = vy = _NO_VERTICES
    else:
        v = np.asarray(obstacle.vertices, float)
        vx, vy = np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1])
    mask = _grid_kernels.raster_mask(float(cx), float(cy), float(reach), vx, vy, float(inflate), r0, r1, c0, c1,
                                float(grid.cell))
    return (r0, r1, c0, c1), mask


def rasterise_reference(obstacle: Obstacle, grid: Grid, inflate: float = 0.0
                        ) -> tuple[tuple[int, int, int, int], np.ndarray]:
    """The numpy form of :func:`rasterise` (the compiled kernel is tested against it)."""
    (r0, r1, c0, c1), (cx, cy, reach) = _bbox(obstacle, grid, inflate)
    if r0 >= r1 or c0 >= c1:
        return (0, 0, 0, 0), np.zeros((0, 0), bool)
    X, Y = grid.centers(r0, r1, c0, c1)
    if obstacle.vertices is None:
        mask = (X - cx) ** 2 + (Y - cy) ** 2 <= reach**2
    else:
        v = np.asarray(obstacle.vertices)
        e = np.roll(v, -1, axis=0) - v  # (m, 2) edges of the CCW outline
        # signed distance to each edge line (positive outside); inside = inside every half-plane
        nrm = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
        rx, ry = X[..., None] - v[:, 0], Y[..., None] - v[:, 1]  # (..., m) offsets from each vertex
        d = rx * nrm[:, 0] + ry * nrm[:, 1]
        mask = (d <= 0).all(axis=-1)
        if inflate > 0:
            # within ``inflate`` of the outline: exact distance to the nearest edge segment (a half-plane
            # test with rounded corners misses cells near obtuse corners and over-marks acute ones)
            t = np.clip((rx * e[:, 0] + ry * e[:, 1]) / (e * e).sum(axis=1), 0.0, 1.0)
            d2 = (rx - t * e[:, 0]) ** 2 + (ry - t * e[:, 1]) ** 2
            mask |= d2.min(axis=-1) <= inflate**2
    return (r0, r1, c0, c1), mask




def occupancy(obstacles: list[Obstacle], grid: Grid, inflate: float = 0.0) -> np.ndarray:
    """A ``grid.shape`` bool array: True where a cell centre is within ``inflate`` of an obstacle."""
    occ = np.zeros(grid.shape, bool)
    for ob in obstacles:
        (r0, r1, c0, c1), mask = rasterise(ob, grid, inflate)
        if mask.size:
            occ[r0:r1, c0:c1] |= mask
    return occ


def wall_margin(grid: Grid, width: float, height: float, margin: float) -> np.ndarray:
    """True on cells whose centre lies within ``margin`` of the arena border (read-only: one array per
    grid and margin, kept, since every new map asks for the same ones)."""
    return _wall_margin(grid, float(width), float(height), float(margin))


@functools.lru_cache(maxsize=64)
def _wall_margin(grid: Grid, width: float, height: float, margin: float) -> np.ndarray:
    X, Y = grid.centers(0, grid.shape[0], 0, grid.shape[1])
    out = (X < margin) | (Y < margin) | (X > width - margin) | (Y > height - margin)
    out.flags.writeable = False
    return out


def obstacle_clearance(obstacles: list[Obstacle], points: np.ndarray) -> np.ndarray:
    """(m,) distance from each of ``points`` (m, 2) to the nearest obstacle outline, negative inside one.

    Exact for circles and convex polygons (``inf`` where there are no obstacles). Used to check points
    handed in from outside (reset options), so a loop over the obstacles near the points is enough.
    """
    p = np.asarray(points, float).reshape(-1, 2)
    best = np.full(len(p), np.inf)
    for ob in obstacles:
        c = np.asarray(ob.center, float)
        near = np.linalg.norm(p - c, axis=1) - ob.radius  # a lower bound of the distance to the outline
        rows = np.flatnonzero(near < best)
        if not len(rows):
            continue
        if ob.vertices is None:
            best[rows] = near[rows]
            continue
        v = np.asarray(ob.vertices, float)
        e = np.roll(v, -1, axis=0) - v
        nrm = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
        rel = p[rows, None, :] - v[None]  # (k, edges, 2)
        inside = (rel * nrm).sum(-1).max(axis=1)  # <= 0 inside the convex outline: minus the depth
        t = np.clip((rel * e).sum(-1) / (e * e).sum(axis=1), 0.0, 1.0)
        outside = np.linalg.norm(rel - t[..., None] * e, axis=-1).min(axis=1)
        best[rows] = np.minimum(best[rows], np.where(inside <= 0, inside, outside))
    return best


def generate_obstacles(config: WorldConfig, rng: np.random.Generator, keep_out: np.ndarray | None = None,
                       fixed: list[Obstacle] | None = None, max_tries: int = 20000) -> list[Obstacle]:
    """Random obstacles until the covered area fraction is within 0.5 pp of ``obstacle_density``.

    ``fixed`` obstacles (a scenario's walls) count towards the density; ``keep_out`` marks cells that
    no random obstacle may cover. Raises ``ValueError`` if the density cannot be reached.
    """
    grid = Grid.for_world(config)
    obstacles = list(fixed or [])
    occ = occupancy(obstacles, grid)
    total = occ.size
    target = config.obstacle_density
    tol = 0.005
    covered = int(occ.sum())
    fill = tuple(_grid_kernels.Fill(occ=occ, keep_out=np.zeros((0, 0), bool) if keep_out is None else keep_out,
                                    use_keep_out=keep_out is not None, cell=float(grid.cell), total=int(total),
                                    target=float(target), tol=tol))  # a plain tuple (swarmpqa._records)
    tries = 0
    while covered / total < target - tol:
        tries += 1
        if tries > max_tries:
            raise ValueError(f"world.obstacle_density {target} could not be reached "
                             f"(stuck at {covered / total:.3f}); lower it or the keep-out area")
        ob = random_obstacle(config, rng)
        # = rasterise(ob, grid); reject if it covers nothing, touches keep_out or overshoots the density
        if ob.vertices is None:
            vx = vy = _NO_VERTICES
        else:
            v = np.asarray(ob.vertices, float)
            vx, vy = np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1])
        got = _grid_kernels.place_obstacle(float(ob.center[0]), float(ob.center[1]), float(ob.radius), vx, vy,
                                           covered, fill)
        if got < 0:
            continue
        covered = got
        obstacles.append(ob)
    return obstacles
