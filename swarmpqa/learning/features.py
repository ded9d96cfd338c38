"""Per-step features of the whole swarm, computed once and shared by the discretisers and the priors.

The observation dict becomes one ``(n, D)`` array (:func:`stack_observations`), and
:class:`FeatureExtractor` derives, in a fixed handful of numpy operations over all robots, one ``(n, C)``
matrix of named scalar columns (:class:`Features`) plus the direction angles of the priors:

================= ===========================================================================
column            meaning (world units, angles as *turns*: fraction of a full circle in [0, 1))
================= ===========================================================================
``range{i}``      sonar reading i (rim distance); a ray that hit a *robot* reads as clear, since
                  robots are the dynamic behaviour's business
``min_range``     the nearest of those readings
``speed``         distance moved last step / step length
``goal_dist``     distance to the goal
``heading_turn``  world heading (0 = +x axis, counter-clockwise)
``goal_turn``     goal bearing relative to the heading (0 = straight ahead, to the left)
``static_turn``   direction of the static repulsion ``F`` over the front readings (0 when none sees
                  an obstacle)
``dynamic_turn``  direction of the repulsion from the predicted robots (only when a strategy uses it)
``nb_dist{j}``    centre distance of the j-th nearest robot (0 where the slot is empty)
``nb_turn{j}``    its bearing relative to the heading (0 where empty)
``nb_closing{j}`` 1 where the gap to it is shrinking
``nb_present{j}`` 1 where the slot holds a robot
``nb_nearest``    distance of the nearest robot, ``inf`` when none is sensed
``front_range``   the nearest front reading (``inf``-free: ``max_range`` when no front ray sees anything)
``cone_range``    the nearest reading of the rays within ``danger_cone`` of the heading (what lies in
                  the robot's way; an obstacle beside it does not block a forward move)
================= ===========================================================================

The static repulsion is the paper's ``F`` (eq. 3): the sum over the *front* readings (the rays within
90 degrees of the heading, ``SensorGeometry.front_rays``) of unit vectors pointing away from the static
obstacles in view, each weighted ``1/d - 1/max_range``; the dynamic one is the same over the
*predicted* positions of the neighbours ``predict_steps`` steps ahead. :class:`Features` also carries
them as angles (``static_alpha``, ``dynamic_alpha``) with ``static_clear`` / ``dynamic_clear`` flags.
All angles come out of a single batched ``arctan2``; everything is float64.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmpqa import libm
from swarmpqa.codes import HIT_ROBOT
from swarmpqa.config import SwarmConfig
from swarmpqa.layout import ObsLayout
from swarmpqa.learning import _kernels as _k

_INV_TWO_PI = 1.0 / (2 * math.pi)


@dataclass(frozen=True)
class SensorGeometry:
    """The env constants the learner needs to read an observation in world units."""

    layout: ObsLayout
    ray_angles: tuple[float, ...]  # radians, + = left
    max_range: float
    d_min: float
    neighbor_range: float
    step_length: float
    radius: float
    diagonal: float
    turn_angles: tuple[float, ...]  # radians, one per action
    front_rays: tuple[int, ...]  # indices of the rays within 90 degrees of the heading (eq. 1, eq. 3)

    @classmethod
    def from_config(cls, config: SwarmConfig) -> SensorGeometry:
        s, r, w = config.sensors, config.robot, config.world
        return cls(ObsLayout.from_config(config), tuple(s.ray_angles), s.max_range, s.d_min,
                   s.neighbor_range, r.step_length, r.radius, float(math.hypot(w.width, w.height)),
                   tuple(r.turn_angles), tuple(s.front_rays))

    def to_dict(self) -> dict[str, Any]:
        """The numbers that must match between a saved learner and the env it is loaded for."""
        return {"obs_size": self.layout.size, "n_rays": self.layout.n_rays,
                "k_neighbors": self.layout.k_neighbors, "ray_angles": list(self.ray_angles),
                "max_range": self.max_range, "d_min": self.d_min, "neighbor_range": self.neighbor_range,
                "step_length": self.step_length, "radius": self.radius, "diagonal": self.diagonal,
                "turn_angles": list(self.turn_angles)}


@dataclass
class Features:
    """Features of ``n`` robots: ``values[:, columns[name]]`` is the named column (see the module doc)."""

    values: np.ndarray  # (n, C)
    columns: Mapping[str, int]
    static_alpha: np.ndarray  # (n,) radians, direction of the static repulsion F
    static_clear: np.ndarray  # (n,) bool: no static obstacle in view
    goal_bearing: np.ndarray  # (n,) radians, relative to the heading
    dynamic_alpha: np.ndarray | None = None  # (n,) radians, repulsion from the predicted robots
    dynamic_clear: np.ndarray | None = None  # (n,) bool: no robot in view

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[:, self.columns[name]]

    @property
    def n(self) -> int:
        return len(self.values)


def stack_observations(observations: Mapping[str, Any], names: Sequence[str], size: int,
                       fallback: Mapping[str, Any] | None = None, check_finite: bool = True) -> np.ndarray:
    """Rows of ``observations[name]`` for ``names`` as one ``(n, size)`` float64 array.

    A name missing from ``observations`` takes its row from ``fallback`` (used for a robot whose next
    observation is absent: a terminal step needs none). Wrong widths and NaN raise ``ValueError`` (NaN only
    with ``check_finite``: a caller that checks the values itself skips the pass; see :func:`not_finite`).
    """
    if not names:
        return np.zeros((0, size))
    try:
        try:
            rows = list(map(observations.__getitem__, names))
        except KeyError:
            rows = [observations[a] if a in observations else fallback[a] for a in names]
        x = np.asarray(rows, dtype=np.float64)
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"observations must be arrays of width {size} for agents {list(names)}: {err}") \
            from err
    if x.ndim != 2 or x.shape[1] != size:
        raise ValueError(f"observations must have width {size}, got array of shape {x.shape}")
    if check_finite and not np.isfinite(x.sum()):  # NaN and inf survive the sum
        raise not_finite(x, names)
    return x


def not_finite(x: np.ndarray, names: Sequence[str]) -> ValueError:
    """The error of stacked observations ``x`` (rows follow ``names``) that hold NaN or inf."""
    bad = [names[i] for i in np.flatnonzero(~np.isfinite(x).all(axis=1))]
    return ValueError(f"observations of agents {bad} contain NaN or inf")


class FeatureExtractor:
    """Computes :class:`Features` from stacked observations.

    ``dynamic_neighbors`` nearest robots (at least one, where the env senses any) are described;
    ``predict_steps`` is the look-ahead of the dynamic repulsion; ``want_dynamic_prior`` skips that
    repulsion when nothing uses it; ``danger_cone`` (radians) picks the rays of ``cone_range``.
    """

    def __init__(self, geometry: SensorGeometry, dynamic_neighbors: int, predict_steps: float,
                 want_dynamic_prior: bool, danger_cone: float = math.pi / 2) -> None:
        self.g = geometry
        lay = geometry.layout
        sl = lay.slices
        self.k_all = lay.k_neighbors
        self.kd = min(max(dynamic_neighbors, 1), self.k_all)  # the coordinator reads the nearest robot
        self.want_dynamic_prior = bool(want_dynamic_prior) and self.k_all > 0
        self.predict = float(predict_steps)
        r, kd = lay.n_rays, self.kd
        self._ranges, self._kinds = sl["ranges"], sl["hit_kind"]
        self._speed = sl["speed"].start
        self._goal_dist = sl["goal"].start + 2
        self._nb, self._mask = sl["neighbors"], sl["neighbor_mask"]
        h, g_start = sl["heading"].start, sl["goal"].start
        self._ycols = np.array([h + 1, g_start + 1])  # sin parts read straight from the observation
        self._xcols = np.array([h, g_start])
        self._mask_cols = np.arange(self._mask.start, self._mask.start + kd)
        ang = np.asarray(geometry.ray_angles)
        front = np.zeros(r, bool)
        front[list(geometry.front_rays)] = True
        # (R, 2): from each hit to the robot; rays outside the front half do not enter F (eq. 3)
        self._away = np.where(front[:, None], -np.stack([np.cos(ang), np.sin(ang)], axis=1), 0.0)
        self._cone = np.flatnonzero(np.abs(ang) <= danger_cone + 1e-9)
        if not len(self._cone):
            self._cone = np.array([int(np.argmin(np.abs(ang)))])
        self._front = np.flatnonzero(front) if front.any() else np.arange(r)
        self._inv_range = 1.0 / geometry.max_range
        names = [f"range{i}" for i in range(r)] + ["min_range", "speed", "goal_dist", "heading_turn",
                                                   "goal_turn", "static_turn"]
        names += [f"nb_turn{j}" for j in range(kd)] + (["dynamic_turn"] if self.want_dynamic_prior else [])
        names += [f"nb_dist{j}" for j in range(kd)] + [f"nb_closing{j}" for j in range(kd)]
        names += [f"nb_present{j}" for j in range(kd)] + ["nb_nearest", "front_range", "cone_range"]
        self.columns = {name: i for i, name in enumerate(names)}
        self._min_col = self.columns["min_range"]
        g = geometry
        self.kernel_params = tuple(_k.FeatureParams(  # the feature kernels' record, a plain tuple
            ranges0=int(self._ranges.start), kinds0=int(self._kinds.start), n_rays=int(r), speed_col=int(self._speed),
            goal_dist_col=int(self._goal_dist), heading_col=int(h), goal_col=int(g_start), nb0=int(self._nb.start),
            k_all=int(self.k_all), kd=int(kd), mask0=int(self._mask.start), want_dyn=bool(self.want_dynamic_prior),
            n_cols=len(self.columns), max_range=float(g.max_range), d_min=float(g.d_min),
            neighbor_range=float(g.neighbor_range), diagonal=float(g.diagonal),
            scale=float(self.predict * g.step_length / g.neighbor_range), two_radius=float(2 * g.radius),
            inv_neighbor_range=float(1.0 / g.neighbor_range), inv_range=float(self._inv_range)))

    @property
    def away(self) -> np.ndarray:
        """``(R, 2)`` the unit vectors from each ray's hit back to the robot, zero for the rays outside the
        front half: the static repulsion ``F`` is ``w @ away`` (eq. 3)."""
        return self._away

    def context_params(self) -> dict[str, Any]:
        """The feature layout's part of the context kernel's ``ContextParams``: where the turn columns and the
        front and cone minima sit, the observation's slices, the sensing geometry, the front and cone rays."""
        lay, g, cols = self.g.layout, self.g, self.columns
        sl = lay.slices
        ints = lambda v: np.ascontiguousarray(v, np.int64)  # noqa: E731
        return dict(first_turn=lay.n_rays + 3, n_turns=3 + self.kd + (1 if self.want_dynamic_prior else 0),
                    col_front=cols["front_range"], col_cone=cols["cone_range"], ranges0=sl["ranges"].start,
                    kinds0=sl["hit_kind"].start, n_rays=lay.n_rays, nb0=sl["neighbors"].start,
                    k_neighbors=lay.k_neighbors, mask0=sl["neighbor_mask"].start,
                    col_static_turn=cols["static_turn"], col_dynamic_turn=cols.get("dynamic_turn", -1),
                    col_nb_present0=cols.get("nb_present0", -1), max_range=float(g.max_range),
                    radius=float(g.radius), neighbor_range=float(g.neighbor_range), step_length=float(g.step_length),
                    front=ints(self._front), cone=ints(self._cone))

    def __call__(self, x: np.ndarray) -> Features:
        values, angles, dyn_clear = self._compute(x)
        feats = Features(values, self.columns, static_alpha=angles[:, 2],
                         static_clear=values[:, -2] >= self.g.max_range, goal_bearing=angles[:, 1])
        if self.want_dynamic_prior:
            feats.dynamic_alpha = angles[:, -1]
            feats.dynamic_clear = dyn_clear
        return feats

    def values(self, x: np.ndarray) -> np.ndarray:
        """Only the ``(n, C)`` feature matrix of :class:`Features` (the learner's hot path)."""
        return self._compute(x)[0]

    def _compute(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # compiled loops (swarmpqa.learning._kernels) around the two numpy calls whose rounding they
        # cannot reproduce: the BLAS product F = w @ away and the vectorised arctan2
        g, lay = self.g, self.g.layout
        r = lay.n_rays
        w = _k.static_weights(x, self._ranges.start, self._kinds.start, r, g.max_range, g.d_min, self._inv_range)
        f = w @ self._away  # (n, 2) the paper's F
        values, ys, xs, dyn_clear = _k.features(x, f, self.kernel_params)
        angles = libm.arctan2(ys, xs)  # heading, goal, static F, robots..., [dynamic F]
        _k.fill_turns(values, angles, r + 3)
        np.min(values.take(self._front, axis=1), axis=1, out=values[:, -2])  # front_range
        np.min(values.take(self._cone, axis=1), axis=1, out=values[:, -1])  # cone_range
        return values, angles, dyn_clear

    def reference(self, x: np.ndarray) -> Features:
        """The numpy formulation of :meth:`__call__` (same numbers; kept as the readable definition)."""
        g, n, kd = self.g, len(x), self.kd
        ranges = np.where(x[:, self._kinds] == HIT_ROBOT, g.max_range, x[:, self._ranges] * g.max_range)
        min_range = ranges.min(axis=1)
        w = 1.0 / np.maximum(ranges, g.d_min) - self._inv_range  # (n, R) repulsion weight, 0 when clear
        f = w @ self._away  # (n, 2) the paper's F
        f += 0.0  # -0.0 -> +0.0, so that "nothing in view" (F = 0) has direction 0, not pi
        ys, xs = [x.take(self._ycols, axis=1), f[:, 1:]], [x.take(self._xcols, axis=1), f[:, :1]]
        if kd:
            nb = x[:, self._nb].reshape(n, self.k_all, 4)
            rel = nb[:, :kd]
            ys.append(rel[..., 1])
            xs.append(rel[..., 0])
            present = x.take(self._mask_cols, axis=1)
            dist = np.hypot(rel[..., 0], rel[..., 1]) * g.neighbor_range  # 0 where empty
            closing = (rel[..., 0] * rel[..., 2] + rel[..., 1] * rel[..., 3]) < 0
            nearest = np.where(present[:, 0] > 0.5, dist[:, 0], np.inf)
        dyn_f = None
        if self.want_dynamic_prior:
            scale = self.predict * g.step_length / g.neighbor_range
            pred = nb[..., :2] + scale * nb[..., 2:]  # (n, k, 2) predicted positions / neighbor_range
            pdist = np.hypot(pred[..., 0], pred[..., 1])  # (n, k), / neighbor_range
            gap = np.maximum(pdist * g.neighbor_range - 2 * g.radius, g.d_min)
            wd = np.where(x[:, self._mask] > 0.5, 1.0 / gap - 1.0 / g.neighbor_range, 0.0)
            np.maximum(wd, 0.0, out=wd)
            dyn_f = -(wd[..., None] * pred / np.maximum(pdist, 1e-9)[..., None]).sum(axis=1)  # (n, 2)
            dyn_f += 0.0
            ys.append(dyn_f[:, 1:])
            xs.append(dyn_f[:, :1])
        angles = libm.arctan2(np.concatenate(ys, axis=1), np.concatenate(xs, axis=1))  # (n, 3 + kd [+ 1])
        turns = (angles * _INV_TWO_PI) % 1.0  # heading, goal, static F, robots..., [dynamic F]
        parts = [ranges, min_range[:, None], x[:, self._speed:self._speed + 1],
                 x[:, self._goal_dist:self._goal_dist + 1] * g.diagonal, turns]
        if kd:
            parts += [dist, closing, present, nearest[:, None]]
        else:
            parts.append(np.full((n, 1), np.inf))
        parts.append(ranges.take(self._front, axis=1).min(axis=1)[:, None])
        parts.append(ranges.take(self._cone, axis=1).min(axis=1)[:, None])
        values = np.concatenate(parts, axis=1)
        feats = Features(values, self.columns, static_alpha=angles[:, 2],
                         static_clear=values[:, -2] >= g.max_range, goal_bearing=angles[:, 1])
        if dyn_f is not None:
            feats.dynamic_alpha = angles[:, -1]
            feats.dynamic_clear = ~(np.abs(dyn_f) > 0).any(axis=1)
        return feats


def make_observation(layout: ObsLayout, *, ranges: Sequence[float] | None = None,
                     kinds: Sequence[int] | None = None, heading: float = 0.0, speed: float = 1.0,
                     goal_bearing: float = 0.0, goal_distance: float = 0.5,
                     neighbors: Sequence[Sequence[float]] = ()) -> np.ndarray:
    """One observation vector of ``layout`` from named parts (for tests, examples and replays).

    ``ranges`` are fractions of ``max_range`` (1 = nothing, the default), ``kinds`` the ``HIT_*`` codes
    (default: obstacle where a range is below 1), ``heading`` and ``goal_bearing`` radians, ``goal_distance``
    a fraction of the arena diagonal, ``neighbors`` rows ``(x ahead, y left, vx, vy)`` already scaled as
    in the layout (positions / neighbor_range, velocities / step_length), nearest first.
    """
    from swarmpqa.codes import HIT_NOTHING, HIT_OBSTACLE

    obs = np.zeros(layout.size, np.float32)
    sl = layout.slices
    r = np.ones(layout.n_rays) if ranges is None else np.asarray(ranges, dtype=float)
    if r.shape != (layout.n_rays,):
        raise ValueError(f"ranges must have {layout.n_rays} entries, got {r.shape}")
    k = np.where(r < 1.0, HIT_OBSTACLE, HIT_NOTHING) if kinds is None else np.asarray(kinds)
    nb = np.asarray(neighbors, dtype=float).reshape(-1, 4)
    if len(nb) > layout.k_neighbors:
        raise ValueError(f"at most {layout.k_neighbors} neighbours fit the layout, got {len(nb)}")
    obs[sl["ranges"]] = r
    obs[sl["hit_kind"]] = k
    obs[sl["heading"]] = (math.cos(heading), math.sin(heading))
    obs[sl["speed"]] = speed
    obs[sl["goal"]] = (math.cos(goal_bearing), math.sin(goal_bearing), goal_distance)
    nbs = obs[sl["neighbors"]].reshape(layout.k_neighbors, 4)
    nbs[:len(nb)] = nb
    obs[sl["neighbors"]] = nbs.ravel()
    obs[sl["neighbor_mask"].start:sl["neighbor_mask"].start + len(nb)] = 1.0
    return obs
