"""Batched sonar ray casting and neighbour sensing for the whole swarm at once.

All rays of all observing robots are cast in a handful of numpy operations: obstacles are culled per
robot by their bounding circles, the surviving (robot, obstacle) pairs are expanded to their edges and
intersected with the robot's rays in one broadcast, and the nearest hit per ray is reduced with
``np.minimum.at``. Robots are cast against as circles the same way, walls analytically. Readings are
rim-to-hit distances (0 = touching) capped at ``max_range``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmpqa.config import SwarmConfig
from swarmpqa.layout import HIT_NOTHING, HIT_OBSTACLE, HIT_ROBOT, HIT_WALL
from swarmpqa.world.geometry import Obstacle


@dataclass
class Readings:
    """What the observing robots sense this step (row k belongs to ``observers[k]``)."""

    observers: np.ndarray  # (m,) robot indices
    ranges: np.ndarray  # (m, R) rim-to-hit distance, <= max_range
    kinds: np.ndarray  # (m, R) HIT_* codes
    hit_ids: np.ndarray  # (m, R) obstacle/robot/wall index hit, -1 for nothing
    nb_index: np.ndarray  # (m, k) neighbour robot indices, -1 where empty
    nb_dist: np.ndarray  # (m, k) centre-to-centre distances, inf where empty


class StaticGeometry:
    """Obstacle outlines packed into padded arrays for the ray caster (built once per map)."""

    def __init__(self, obstacles: list[Obstacle]) -> None:
        polys = [(j, np.asarray(o.vertices, float)) for j, o in enumerate(obstacles) if o.vertices is not None]
        circles = [(j, o) for j, o in enumerate(obstacles) if o.vertices is None]
        e_max = max((len(v) for _, v in polys), default=1)
        n = len(polys)
        self.poly_ids = np.array([j for j, _ in polys], dtype=np.int64)  # (P,)
        self.poly_center = np.array([obstacles[j].center for j, _ in polys], float).reshape(n, 2)
        self.poly_radius = np.array([obstacles[j].radius for j, _ in polys], float)
        a = np.zeros((n, e_max, 2))
        e = np.zeros((n, e_max, 2))
        valid = np.zeros((n, e_max), bool)
        for k, (_, v) in enumerate(polys):
            m = len(v)
            a[k, :m] = v
            e[k, :m] = np.roll(v, -1, axis=0) - v
            valid[k, :m] = True
        self.edge_a, self.edge_e, self.edge_valid = a, e, valid  # (P, E, 2), (P, E, 2), (P, E)
        self.circle_ids = np.array([j for j, _ in circles], dtype=np.int64)
        self.circle_center = np.array([o.center for _, o in circles], float).reshape(-1, 2)
        self.circle_radius = np.array([o.radius for _, o in circles], float)


def _cross(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    return ax * by - ay * bx


class SonarModel:
    """The 7-ray sonar plus k-nearest-neighbour sensing, configured by ``config.sensors``."""

    def __init__(self, config: SwarmConfig) -> None:
        self.config = config
        s = config.sensors
        self.ray_angles = np.asarray(s.ray_angles)  # (R,)
        self.max_range = s.max_range
        self.radius = config.robot.radius
        self.k = s.k_neighbors
        self.neighbor_range = s.neighbor_range
        self.width, self.height = config.world.width, config.world.height

    def sense(self, geometry: StaticGeometry, positions: np.ndarray, headings: np.ndarray,
              in_space: np.ndarray, observers: np.ndarray) -> Readings:
        """Cast every observer's rays; robots ``in_space`` are obstacles to each other."""
        p = positions[observers]  # (m, 2)
        m = len(observers)
        ang = headings[observers][:, None] + self.ray_angles[None, :]  # (m, R)
        ux, uy = np.cos(ang), np.sin(ang)
        t_cap = self.radius + self.max_range
        best = np.full(ang.shape, t_cap)
        kind = np.full(ang.shape, HIT_NOTHING, dtype=np.int64)
        ident = np.full(ang.shape, -1, dtype=np.int64)

        self._walls(p, ux, uy, best, kind, ident, t_cap)
        reach = t_cap
        if len(geometry.poly_ids):
            d = np.linalg.norm(p[:, None, :] - geometry.poly_center[None], axis=-1)  # (m, P)
            ri, pj = np.nonzero(d <= reach + geometry.poly_radius[None])
            if len(ri):
                self._polygons(geometry, p, ux, uy, ri, pj, best, kind, ident)
        if len(geometry.circle_ids):
            d = np.linalg.norm(p[:, None, :] - geometry.circle_center[None], axis=-1)
            ri, cj = np.nonzero(d <= reach + geometry.circle_radius[None])
            if len(ri):
                self._circles(p, ux, uy, ri, geometry.circle_center[cj], geometry.circle_radius[cj],
                              geometry.circle_ids[cj], HIT_OBSTACLE, best, kind, ident)

        # robots: one distance matrix serves the ray cull and the neighbour search
        others = np.flatnonzero(in_space)
        dmat = np.linalg.norm(p[:, None, :] - positions[others][None], axis=-1)  # (m, n_in)
        dmat[others[None, :] == observers[:, None]] = np.inf
        ri, oj = np.nonzero(dmat <= reach + self.radius)
        if len(ri):
            self._circles(p, ux, uy, ri, positions[others[oj]], np.full(len(oj), self.radius),
                          others[oj], HIT_ROBOT, best, kind, ident)

        ranges = np.clip(best - self.radius, 0.0, self.max_range)
        nb_index, nb_dist = self._neighbors(dmat, others, m)
        return Readings(observers, ranges, kind, ident, nb_index, nb_dist)

    # ------------------------------------------------------------------ primitives
    def _walls(self, p, ux, uy, best, kind, ident, t_cap) -> None:
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(ux > 1e-12, (self.width - p[:, :1]) / ux,
                          np.where(ux < -1e-12, -p[:, :1] / ux, np.inf))
            ty = np.where(uy > 1e-12, (self.height - p[:, 1:]) / uy,
                          np.where(uy < -1e-12, -p[:, 1:] / uy, np.inf))
        wall_x = np.where(ux > 0, 1, 3)  # right wall 1, left wall 3 (bottom 0, top 2)
        wall_y = np.where(uy > 0, 2, 0)
        t = np.minimum(tx, ty)
        wid = np.where(tx <= ty, wall_x, wall_y)
        hit = t < best
        best[hit] = t[hit]
        kind[hit] = HIT_WALL
        ident[hit] = wid[hit]

    def _polygons(self, g: StaticGeometry, p, ux, uy, ri, pj, best, kind, ident) -> None:
        a = g.edge_a[pj]  # (q, E, 2)
        e = g.edge_e[pj]
        valid = g.edge_valid[pj]  # (q, E)
        qx = (a[..., 0] - p[ri, 0:1])[:, None, :]  # (q, 1, E): a - p
        qy = (a[..., 1] - p[ri, 1:2])[:, None, :]
        rx, ry = ux[ri][:, :, None], uy[ri][:, :, None]  # (q, R, 1)
        ex, ey = e[..., 0][:, None, :], e[..., 1][:, None, :]
        den = _cross(rx, ry, ex, ey)  # (q, R, E)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = _cross(qx, qy, ex, ey) / den
            s = _cross(qx, qy, rx, ry) / den
        ok = valid[:, None, :] & (np.abs(den) > 1e-12) & (s >= 0) & (s <= 1) & (t >= 0)
        t = np.where(ok, t, np.inf).min(axis=2)  # (q, R)
        self._reduce(ri, t, g.poly_ids[pj], HIT_OBSTACLE, best, kind, ident)

    def _circles(self, p, ux, uy, ri, centers, radii, ids, code, best, kind, ident) -> None:
        cx = (centers[:, 0] - p[ri, 0])[:, None]  # (q, 1)
        cy = (centers[:, 1] - p[ri, 1])[:, None]
        proj = cx * ux[ri] + cy * uy[ri]  # (q, R)
        perp2 = cx**2 + cy**2 - proj**2
        disc = radii[:, None] ** 2 - perp2
        with np.errstate(invalid="ignore"):
            t = proj - np.sqrt(disc)
        t = np.where((disc >= 0) & (t >= 0), t, np.inf)
        self._reduce(ri, t, ids, code, best, kind, ident)

    @staticmethod
    def _reduce(ri, t, ids, code, best, kind, ident) -> None:
        """Fold per-pair hit distances ``t`` (q, R) into the per-robot nearest hits."""
        if not len(ri):
            return
        cand = np.full(best.shape, np.inf)
        np.minimum.at(cand, ri, t)
        hit = cand < best
        if not hit.any():
            return
        best[hit] = cand[hit]
        kind[hit] = code
        # which pair produced the winning distance
        winners = (t == cand[ri]) & hit[ri]
        q_idx, r_idx = np.nonzero(winners)
        ident[ri[q_idx], r_idx] = ids[q_idx]

    def _neighbors(self, dmat: np.ndarray, others: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
        k = self.k
        idx = np.full((m, k), -1, dtype=np.int64)
        dist = np.full((m, k), np.inf)
        if k == 0 or dmat.shape[1] == 0:
            return idx, dist
        kk = min(k, dmat.shape[1])
        if dmat.shape[1] > kk:
            part = np.argpartition(dmat, kk - 1, axis=1)[:, :kk]
        else:
            part = np.broadcast_to(np.arange(dmat.shape[1]), (m, kk))
        dsel = np.take_along_axis(dmat, part, axis=1)
        order = np.argsort(dsel, axis=1, kind="stable")
        part = np.take_along_axis(part, order, axis=1)
        dsel = np.take_along_axis(dsel, order, axis=1)
        inside = dsel <= self.neighbor_range
        idx[:, :kk] = np.where(inside, others[part], -1)
        dist[:, :kk] = np.where(inside, dsel, np.inf)
        return idx, dist
