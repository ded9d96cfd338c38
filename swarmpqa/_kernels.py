"""Compiled inner loops of the sonar (numba, cached on disk after the first call).

The sensor model casts every ray of every observing robot against the walls, the static obstacles
near it (looked up in a uniform bucket grid built once per map) and the robots near it (a bucket grid
rebuilt every step by counting sort), and finds the k nearest robots in the same pass. Everything is
O(robots x local density), so the cost per robot stays flat as the swarm grows.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from swarmpqa.codes import HIT_NOTHING, HIT_OBSTACLE, HIT_ROBOT, HIT_WALL

# the columns of an obstacle's row of the packed geometry (one 64-byte line an obstacle: the sonar reads an
# obstacle's centre, bounding radius, kind and edge range at once) and of an edge's row
OB_X, OB_Y, OB_RADIUS, OB_CIRCLE, OB_E0, OB_E1 = range(6)
OB_COLUMNS = 8
ED_AX, ED_AY, ED_EX, ED_EY = range(4)
ED_COLUMNS = 4


class Robots(NamedTuple):
    """The robots' state arrays of a batch, one row per slot (updated in place by the step)."""

    positions: np.ndarray  # (S, 2)
    headings: np.ndarray  # (S,) radians
    velocities: np.ndarray  # (S, 2) the last step's displacement
    goals: np.ndarray  # (S, 2)
    in_space: np.ndarray  # (S,) bool: in its period (in its world)


class SonarOut(NamedTuple):
    """What :func:`cast` writes for its ``m`` observers (row ``o`` belongs to ``observers[o]``)."""

    ranges: np.ndarray  # (m, R) rim-to-hit distance
    kinds: np.ndarray  # (m, R) HIT_* codes
    ids: np.ndarray  # (m, R) index hit, -1 for nothing
    nb_idx: np.ndarray  # (m, k) neighbour slots nearest first, -1 where empty
    nb_dist: np.ndarray  # (m, k) centre-to-centre distances, inf where empty
    clearance: np.ndarray  # (m,) rim gap to the nearest wall/obstacle, capped


class ObsParams(NamedTuple):
    """The constants of :func:`assemble_obs`: the scales of the normalised columns, the column offsets of
    :mod:`swarmpqa.layout` and the per-column clip bounds."""

    max_range: float
    step_length: float
    nb_range: float
    diagonal: float
    off_hit: int
    off_head: int
    off_speed: int
    off_goal: int
    off_nb: int
    off_mask: int
    lo: np.ndarray  # (D,)
    hi: np.ndarray  # (D,)


@njit(cache=True)
def bucket_obstacles(cx, cy, rad, reach, cell, nx, ny):
    """CSR buckets: obstacle j is listed in every cell within ``reach + rad[j]`` of its centre's box."""
    n = cx.shape[0]
    counts = np.zeros(nx * ny + 1, np.int32)
    for pass_ in range(2):
        fill = counts.copy() if pass_ == 1 else counts
        if pass_ == 1:
            items = np.empty(counts[-1], np.int32)
        for j in range(n):
            r = reach + rad[j]
            c0 = max(int((cx[j] - r) / cell), 0)
            c1 = min(int((cx[j] + r) / cell), nx - 1)
            r0 = max(int((cy[j] - r) / cell), 0)
            r1 = min(int((cy[j] + r) / cell), ny - 1)
            for row in range(r0, r1 + 1):
                for col in range(c0, c1 + 1):
                    c = row * nx + col
                    if pass_ == 0:
                        counts[c + 1] += 1
                    else:
                        items[fill[c]] = j
                        fill[c] += 1
        if pass_ == 0:
            for c in range(nx * ny):
                counts[c + 1] += counts[c]
    return counts, items


@njit(cache=True)
def _ray_circle(px, py, ux, uy, cx, cy, r):
    qx, qy = cx - px, cy - py
    proj = qx * ux + qy * uy
    disc = r * r - (qx * qx + qy * qy - proj * proj)
    if disc < 0.0:
        return np.inf
    t = proj - math.sqrt(disc)
    return t if t >= 0.0 else np.inf


@njit(cache=True)
def _wall(p, u, extent, far, near):
    """Distance along a ray from coordinate ``p`` with direction component ``u`` to the arena wall it meets
    on that axis (``extent``: the far wall's coordinate) and that wall's id (``far`` or ``near``); ``inf``
    and -1 when the ray runs parallel to both."""
    if u > 1e-12:
        return (extent - p) / u, far
    if u < -1e-12:
        return -p / u, near
    return np.inf, -1


@njit(cache=True)
def _robot_buckets(pos, in_space, base, n, cell, nx, ny, start, fill, rc, items):
    """CSR buckets of the robots ``base .. base + n - 1`` that are in the world, in index order, written into
    the caller's buffers (``start`` and ``fill``: ``nx * ny + 1`` entries; ``rc`` and ``items``: ``n``; the
    first ``start[-1]`` entries of ``items`` are the buckets' robots), which one call of :func:`cast` reuses
    for every world."""
    start[:] = 0
    for jj in range(n):
        j = base + jj
        if in_space[j]:
            col = min(max(int(pos[j, 0] / cell), 0), nx - 1)
            row = min(max(int(pos[j, 1] / cell), 0), ny - 1)
            rc[jj] = row * nx + col
            start[rc[jj] + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill[:] = start
    for jj in range(n):
        if in_space[base + jj]:
            items[fill[rc[jj]]] = base + jj
            fill[rc[jj]] += 1


@njit(cache=True)
def cast(pos, hd, in_space, observers, n_per_world, geo, sonar, out):
    """Fill ``out`` (a :class:`SonarOut`: ranges/kinds/ids (m, R), nb_idx/nb_dist (m, k), clearance (m,))
    for the ``observers``.

    Robots are slots of a flat batch: slot ``s`` is robot ``s % n_per_world`` of world ``s // n_per_world``
    (one world: slot = robot index); ``observers`` are ascending slots, and robots see only robots and
    obstacles of their own world. ``geo`` is a :class:`swarmpqa.sensors.Geometry` (row ``w`` = world ``w``),
    ``sonar`` a :class:`swarmpqa.sensors.SonarParams`.
    """
    ranges, kinds, ids, nb_idx, nb_dist, clearance = out
    ray_angles, radius, max_range, width, height, k, nb_range, ob_cell, ob_nx, ob_ny, clearance_cap = sonar
    start, items, obstacles, edges = geo
    n_rays = ray_angles.shape[0]
    t_cap = radius + max_range
    # robot buckets (cell >= both the ray reach and the neighbour range, so 3x3 cells suffice)
    rcell = max(t_cap + radius, nb_range)
    rnx = int(width / rcell) + 1
    rny = int(height / rcell) + 1
    world = -1
    dirs = np.empty((n_rays, 2))  # the observer's ray directions (cos, sin), formed once per robot
    rstart, rfill = np.zeros(rnx * rny + 1, np.int64), np.zeros(rnx * rny + 1, np.int64)  # robot buckets, per world
    rc, ritems = np.zeros(n_per_world, np.int64), np.zeros(n_per_world, np.int64)
    for o in range(observers.shape[0]):
        i = observers[o]
        if i // n_per_world != world:
            world = i // n_per_world
            _robot_buckets(pos, in_space, world * n_per_world, n_per_world, rcell, rnx, rny, rstart, rfill, rc, ritems)
            ob_start, ob_items, ob, ed = start[world], items[world], obstacles[world], edges[world]  # its row
        px, py = pos[i, 0], pos[i, 1]
        for q in range(n_rays):  # walls first: each ray's best hit so far, in ranges / kinds / ids
            a = hd[i] + ray_angles[q]
            ux, uy = math.cos(a), math.sin(a)
            dirs[q, 0], dirs[q, 1] = ux, uy
            best, kind, ident = t_cap, HIT_NOTHING, -1
            t, w = _wall(px, ux, width, 1, 3)
            ty, wy = _wall(py, uy, height, 2, 0)
            if ty < t:
                t, w = ty, wy
            if t < best:
                best, kind, ident = t, HIT_WALL, w
            ranges[o, q], kinds[o, q], ids[o, q] = best, kind, ident
        # static obstacles in this robot's bucket, each against every ray in bucket order (so each ray meets
        # its candidates in the order a ray-by-ray pass would: the same hits, ties to the first)
        # and the clearance, over the same candidates in the same order
        gap = min(min(px, width - px, py, height - py) - radius, clearance_cap)
        col = min(max(int(px / ob_cell), 0), ob_nx - 1)
        row = min(max(int(py / ob_cell), 0), ob_ny - 1)
        c = row * ob_nx + col
        for s in range(ob_start[c], ob_start[c + 1]):
            j = ob_items[s]
            dx, dy = ob[j, OB_X] - px, ob[j, OB_Y] - py
            rj = ob[j, OB_RADIUS]
            d2 = dx * dx + dy * dy
            gap = _closer(j, px, py, math.sqrt(d2), radius, ob, ed, gap)
            far = t_cap + rj + 1.0
            if d2 > far * far:  # beyond every ray's reach by a margin far above rounding: no ray can hit it
                continue
            for q in range(n_rays):
                ux, uy = dirs[q, 0], dirs[q, 1]
                best = ranges[o, q]
                proj = dx * ux + dy * uy
                # cull: obstacle entirely behind the ray or farther than the best hit
                if proj + rj < 0.0 or proj - rj > best:
                    continue
                if d2 - proj * proj > rj * rj:
                    continue
                if ob[j, OB_CIRCLE] != 0.0:
                    t = _ray_circle(px, py, ux, uy, ob[j, OB_X], ob[j, OB_Y], rj)
                    if t < best:
                        ranges[o, q], kinds[o, q], ids[o, q] = t, HIT_OBSTACLE, j
                    continue
                for e in range(int(ob[j, OB_E0]), int(ob[j, OB_E1])):
                    qx, qy = ed[e, ED_AX] - px, ed[e, ED_AY] - py
                    den = ux * ed[e, ED_EY] - uy * ed[e, ED_EX]
                    if abs(den) < 1e-12:
                        continue
                    t = (qx * ed[e, ED_EY] - qy * ed[e, ED_EX]) / den
                    sv = (qx * uy - qy * ux) / den
                    if t >= 0.0 and 0.0 <= sv <= 1.0 and t < best:
                        best = t
                        ranges[o, q], kinds[o, q], ids[o, q] = t, HIT_OBSTACLE, j
        # robots in the 3x3 neighbouring cells: rays and k nearest
        for kk in range(k):
            nb_idx[o, kk] = -1
            nb_dist[o, kk] = np.inf
        col = min(max(int(px / rcell), 0), rnx - 1)
        row = min(max(int(py / rcell), 0), rny - 1)
        for rr in range(max(row - 1, 0), min(row + 2, rny)):
            for cc in range(max(col - 1, 0), min(col + 2, rnx)):
                c = rr * rnx + cc
                for s in range(rstart[c], rstart[c + 1]):
                    j = ritems[s]
                    if j == i:
                        continue
                    dx, dy = pos[j, 0] - px, pos[j, 1] - py
                    d = math.sqrt(dx * dx + dy * dy)
                    if d <= nb_range and k > 0 and d < nb_dist[o, k - 1]:
                        m = k - 1
                        while m > 0 and (nb_dist[o, m - 1] > d or (nb_dist[o, m - 1] == d and nb_idx[o, m - 1] > j)):
                            nb_dist[o, m] = nb_dist[o, m - 1]
                            nb_idx[o, m] = nb_idx[o, m - 1]
                            m -= 1
                        nb_dist[o, m] = d
                        nb_idx[o, m] = j
                    if d > t_cap + radius:
                        continue
                    for q in range(n_rays):
                        t = _ray_circle(px, py, dirs[q, 0], dirs[q, 1], pos[j, 0], pos[j, 1], radius)
                        if t < ranges[o, q]:
                            ranges[o, q] = t
                            kinds[o, q] = HIT_ROBOT
                            ids[o, q] = j
        for q in range(n_rays):
            v = ranges[o, q] - radius
            ranges[o, q] = min(max(v, 0.0), max_range)
        clearance[o] = gap


@njit(cache=True)
def assemble_obs(idx, robots, ranges, kinds, nb_idx, moved, params, obs):
    """Write the flat observation rows (see :mod:`swarmpqa.layout`) of robots ``idx`` into ``obs``
    (``robots`` a :class:`Robots`, ``params`` an :class:`ObsParams`)."""
    positions, headings, velocities, goals, in_space = robots
    (max_range, step_length, nb_range, diagonal, off_hit, off_head, off_speed, off_goal, off_nb, off_mask,
     lo, hi) = params
    pos, hd, vel, diag = positions, headings, velocities, diagonal
    m, n_rays = ranges.shape
    k = nb_idx.shape[1]
    for o in range(m):
        i = idx[o]
        c, s = math.cos(hd[i]), math.sin(hd[i])
        for q in range(n_rays):
            obs[o, q] = ranges[o, q] / max_range
            obs[o, off_hit + q] = kinds[o, q]
        obs[o, off_head] = c
        obs[o, off_head + 1] = s
        obs[o, off_speed] = moved[o] / step_length
        tx, ty = goals[i, 0] - pos[i, 0], goals[i, 1] - pos[i, 1]
        gx, gy = c * tx + s * ty, -s * tx + c * ty
        gd = math.sqrt(gx * gx + gy * gy)
        if gd > 0.0:
            obs[o, off_goal], obs[o, off_goal + 1] = gx / gd, gy / gd
        else:
            obs[o, off_goal], obs[o, off_goal + 1] = 1.0, 0.0
        obs[o, off_goal + 2] = gd / diag
        for kk in range(k):
            j = nb_idx[o, kk]
            b = off_nb + 4 * kk
            if j < 0:
                obs[o, b] = obs[o, b + 1] = obs[o, b + 2] = obs[o, b + 3] = 0.0
                obs[o, off_mask + kk] = 0.0
                continue
            rx, ry = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
            vx, vy = vel[j, 0] - vel[i, 0], vel[j, 1] - vel[i, 1]
            obs[o, b] = (c * rx + s * ry) / nb_range
            obs[o, b + 1] = (-s * rx + c * ry) / nb_range
            obs[o, b + 2] = (c * vx + s * vy) / step_length
            obs[o, b + 3] = (-s * vx + c * vy) / step_length
            obs[o, off_mask + kk] = 1.0
        for d in range(obs.shape[1]):
            obs[o, d] = min(max(obs[o, d], lo[d]), hi[d])


@njit(cache=True)
def _closer(j, px, py, dc, radius, ob, ed, best):
    """``best``, or the rim gap of a robot at (px, py) to obstacle ``j`` (centre distance ``dc``) where that
    is smaller: the clearance of :func:`cast` (rim to the nearest wall or obstacle in any direction), one
    candidate at a time."""
    rj = ob[j, OB_RADIUS]
    if dc - rj - radius >= best:
        return best
    if ob[j, OB_CIRCLE] != 0.0:
        d = dc - rj - radius
    else:
        d2 = np.inf
        for e in range(int(ob[j, OB_E0]), int(ob[j, OB_E1])):
            ex, ey = ed[e, ED_EX], ed[e, ED_EY]
            qx, qy = px - ed[e, ED_AX], py - ed[e, ED_AY]
            ll = ex * ex + ey * ey
            t = (qx * ex + qy * ey) / ll if ll > 0 else 0.0
            t = min(max(t, 0.0), 1.0)
            dx, dy = qx - t * ex, qy - t * ey
            d2 = min(d2, dx * dx + dy * dy)
        d = math.sqrt(d2) - radius
    return d if d < best else best


@njit(cache=True)
def motion(idx, before, pos, goals, goal_radius, velocities, moved, dist_before, dist_after, arrived, steps,
           path_length):
    """Per-robot bookkeeping of one step: displacement (into ``velocities``), distance flown, goal distances;
    the period tracker's ``steps`` and ``path_length`` (indexed by robot) are advanced in place."""
    for o in range(idx.shape[0]):
        i = idx[o]
        dx, dy = pos[i, 0] - before[o, 0], pos[i, 1] - before[o, 1]
        velocities[i, 0], velocities[i, 1] = dx, dy
        moved[o] = math.sqrt(dx * dx + dy * dy)
        gx, gy = goals[i, 0], goals[i, 1]
        dist_before[o] = math.sqrt((gx - before[o, 0]) ** 2 + (gy - before[o, 1]) ** 2)
        dist_after[o] = math.sqrt((gx - pos[i, 0]) ** 2 + (gy - pos[i, 1]) ** 2)
        arrived[o] = dist_after[o] <= goal_radius
        steps[i] += 1
        path_length[i] += moved[o]
