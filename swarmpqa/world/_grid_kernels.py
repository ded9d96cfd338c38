"""Compiled grid kernels of the world's geometry (numba, cached on disk after the first call): the
occupancy raster of obstacles (exact and packed), the keep-out test of obstacle placement, and A* over the
free cells (the grid shortest path of the period metrics). Sensing has its own kernels
(``swarmpqa/_kernels.py``); nothing here reads a sensor.
"""

from __future__ import annotations

import heapq
import math
from typing import NamedTuple

import numpy as np
from numba import njit


class Fill(NamedTuple):
    """The state and targets of one obstacle fill (:func:`place_obstacle`)."""

    occ: np.ndarray  # (rows, cols) bool, updated in place: the cells covered so far
    keep_out: np.ndarray  # (rows, cols) bool: cells no random obstacle may cover (any shape when unused)
    use_keep_out: bool
    cell: float  # the grid's cell size
    total: int  # cells in the grid
    target: float  # the covered fraction sought
    tol: float  # how far above it a candidate may push it


@njit(cache=True)
def astar(passable, r0, c0, r1, c1, cell):
    """Shortest 8-connected path length from cell (r0, c0) to (r1, c1) over ``passable`` (inf if none).

    Diagonal moves need both side cells passable (no corner cutting), as in ``FreeSpace``'s graph;
    the octile heuristic is admissible and consistent, so the first pop of the goal is optimal.
    """
    h, w = passable.shape
    if not (passable[r0, c0] and passable[r1, c1]):
        return np.inf
    sq2 = math.sqrt(2.0)
    g = np.full(h * w, np.inf)
    closed = np.zeros(h * w, np.bool_)
    start, goal = r0 * w + c0, r1 * w + c1
    g[start] = 0.0
    heap = [(0.0, start)]
    drs = (0, 0, 1, -1, 1, 1, -1, -1)
    dcs = (1, -1, 0, 0, 1, -1, 1, -1)
    while heap:
        _, u = heapq.heappop(heap)
        if u == goal:
            return g[u] * cell
        if closed[u]:
            continue
        closed[u] = True
        ur, uc = u // w, u % w
        for k in range(8):
            vr, vc = ur + drs[k], uc + dcs[k]
            if vr < 0 or vr >= h or vc < 0 or vc >= w or not passable[vr, vc]:
                continue
            if k >= 4:
                if not (passable[ur, vc] and passable[vr, uc]):
                    continue
                step = sq2
            else:
                step = 1.0
            v = vr * w + vc
            nd = g[u] + step
            if nd < g[v]:
                g[v] = nd
                dr, dc = abs(vr - r1), abs(vc - c1)
                heapq.heappush(heap, (nd + max(dr, dc) + (sq2 - 1.0) * min(dr, dc), v))
    return np.inf


@njit(cache=True)
def raster_mask(cx, cy, reach, vx, vy, inflate, r0, r1, c0, c1, cell):
    """Cells of rows ``r0:r1``, cols ``c0:c1`` whose centre lies in the obstacle grown by ``inflate``.

    A circle when ``vx`` is empty (centre ``cx, cy``, radius ``reach`` = radius + inflate), else the CCW
    polygon ``vx, vy``: inside every edge's half-plane, or within ``inflate`` of an edge segment. The
    arithmetic is that of the numpy form it replaced, term for term, so the masks are identical.
    """
    mask = np.zeros((r1 - r0, c1 - c0), np.bool_)
    m = vx.shape[0]
    ex, ey, n0, n1, ee = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    for k in range(m):
        ex[k] = vx[(k + 1) % m] - vx[k]
        ey[k] = vy[(k + 1) % m] - vy[k]
        ee[k] = ex[k] * ex[k] + ey[k] * ey[k]
        length = math.sqrt(ee[k])
        n0[k], n1[k] = ey[k] / length, -ex[k] / length
    for r in range(r0, r1):
        y = (r + 0.5) * cell
        for c in range(c0, c1):
            x = (c + 0.5) * cell
            if m == 0:
                mask[r - r0, c - c0] = (x - cx) ** 2 + (y - cy) ** 2 <= reach ** 2
                continue
            inside = True
            for k in range(m):
                if (x - vx[k]) * n0[k] + (y - vy[k]) * n1[k] > 0:
                    inside = False
                    break
            if not inside and inflate > 0:
                best = np.inf
                for k in range(m):
                    rx, ry = x - vx[k], y - vy[k]
                    t = min(max((rx * ex[k] + ry * ey[k]) / ee[k], 0.0), 1.0)
                    best = min(best, (rx - t * ex[k]) ** 2 + (ry - t * ey[k]) ** 2)
                inside = best <= inflate ** 2
            mask[r - r0, c - c0] = inside
    return mask


@njit(cache=True)
def place_obstacle(cx, cy, radius, vx, vy, covered, fill):
    """One candidate of ``geometry.generate_obstacles`` (centre, bounding radius, outline ``vx``/``vy``):
    rasterise it (``rasterise``: its bounding rows and cols, then :func:`raster_mask`), reject it when it
    covers no cell, touches ``fill.keep_out`` (when ``fill.use_keep_out``) or would push the covered
    fraction (``covered`` cells so far) above ``fill.target + fill.tol``; else mark its cells in
    ``fill.occ`` and return the new count of covered cells (-1: rejected). ``fill`` is a :class:`Fill`.
    The arithmetic is that of the numpy steps it replaced, so the same candidates are kept."""
    occ, keep_out, use_keep_out, cell, total, target, tol = fill
    n_rows, n_cols = occ.shape
    reach = radius + 0.0
    r0 = max(int((cy - reach) / cell), 0)
    r1 = min(int((cy + reach) / cell) + 1, n_rows)
    c0 = max(int((cx - reach) / cell), 0)
    c1 = min(int((cx + reach) / cell) + 1, n_cols)
    if r0 >= r1 or c0 >= c1:
        return -1
    mask = raster_mask(cx, cy, reach, vx, vy, 0.0, r0, r1, c0, c1, cell)
    some = False
    new = 0
    for r in range(r1 - r0):
        for c in range(c1 - c0):
            if mask[r, c]:
                some = True
                if use_keep_out and keep_out[r0 + r, c0 + c]:
                    return -1
                if not occ[r0 + r, c0 + c]:
                    new += 1
    if not some or (covered + new) / total > target + tol:
        return -1
    for r in range(r1 - r0):
        for c in range(c1 - c0):
            if mask[r, c]:
                occ[r0 + r, c0 + c] = True
    return covered + new


@njit(cache=True)
def occupancy_packed(cx, cy, rad, e0, e1, ax, ay, inflate, cell, n_rows, n_cols):
    """``geometry.occupancy`` of a map given as :class:`swarmpqa.sensors.StaticGeometry` arrays: every
    obstacle's :func:`raster_mask` (a circle where it has no edges) over the grid rows and cols its
    ``rasterise`` spans, or-ed into one ``(n_rows, n_cols)`` grid -- the same masks, in one call."""
    occ = np.zeros((n_rows, n_cols), np.bool_)
    for j in range(cx.shape[0]):
        reach = rad[j] + inflate
        r0 = max(int((cy[j] - reach) / cell), 0)
        r1 = min(int((cy[j] + reach) / cell) + 1, n_rows)
        c0 = max(int((cx[j] - reach) / cell), 0)
        c1 = min(int((cx[j] + reach) / cell) + 1, n_cols)
        if r0 >= r1 or c0 >= c1:
            continue
        mask = raster_mask(cx[j], cy[j], reach, ax[e0[j]:e1[j]], ay[e0[j]:e1[j]], inflate, r0, r1, c0, c1, cell)
        for r in range(r1 - r0):
            for c in range(c1 - c0):
                if mask[r, c]:
                    occ[r0 + r, c0 + c] = True
    return occ


@njit(cache=True)
def carve(mask, disc, r, c):
    """Clear in ``mask`` the cells under ``disc`` ``(2k + 1, 2k + 1)`` centred on cell ``(r, c)`` (clipped to the
    grid): ``mask[r0:r1, c0:c1] &= ~disc[...]`` of the overlapping window, the cells a placed point keeps
    other placements out of."""
    h, w = mask.shape
    k = disc.shape[0] // 2
    for i in range(max(r - k, 0), min(r + k + 1, h)):
        for j in range(max(c - k, 0), min(c + k + 1, w)):
            if disc[i - r + k, j - c + k]:
                mask[i, j] = False
