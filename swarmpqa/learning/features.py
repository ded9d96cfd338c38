"""Per-step features of the whole swarm, computed once and shared by discretisers and priors.

The observation dict is turned into one ``(n, D)`` array (:func:`stack_observations`), and
:class:`FeatureExtractor` derives, in a fixed handful of numpy operations over all robots, everything the
state abstractions and the PQA priors need: static ranges in world units (rays that hit a *robot* are
treated as clear, since robots are the dynamic behaviour's business), speed, world heading, goal
bearing and distance, the nearest robots' bearing / distance / closing flag, and the directions of the
repulsion vectors (the paper's ``F``, eq. 3) from the static obstacles and from the *predicted*
positions of the neighbours. All angles come out of a single batched ``arctan2``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmpqa.config import SwarmConfig
from swarmpqa.layout import HIT_ROBOT, ObsLayout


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

    @classmethod
    def from_config(cls, config: SwarmConfig) -> SensorGeometry:
        s, r, w = config.sensors, config.robot, config.world
        return cls(ObsLayout.from_config(config), tuple(s.ray_angles), s.max_range, s.d_min,
                   s.neighbor_range, r.step_length, r.radius, float(math.hypot(w.width, w.height)),
                   tuple(r.turn_angles))

    def to_dict(self) -> dict[str, Any]:
        """The numbers that must match between a saved learner and the env it is loaded for."""
        return {"obs_size": self.layout.size, "n_rays": self.layout.n_rays,
                "k_neighbors": self.layout.k_neighbors, "ray_angles": list(self.ray_angles),
                "max_range": self.max_range, "d_min": self.d_min, "neighbor_range": self.neighbor_range,
                "step_length": self.step_length, "radius": self.radius, "diagonal": self.diagonal,
                "turn_angles": list(self.turn_angles)}


@dataclass
class Features:
    """Features of ``n`` robots (row i = the i-th observation). Angles in radians, lengths world units."""

    ranges: np.ndarray  # (n, R) static rim distances; robot hits read as max_range
    speed: np.ndarray  # (n,) fraction of a step moved last step
    heading: np.ndarray  # (n,) world heading
    goal_bearing: np.ndarray  # (n,) relative to the heading, + = left
    goal_dist: np.ndarray  # (n,)
    nb_mask: np.ndarray  # (n, kd) bool: slot holds a robot
    nb_bearing: np.ndarray  # (n, kd)
    nb_dist: np.ndarray  # (n, kd) centre to centre; neighbor_range where empty
    nb_closing: np.ndarray  # (n, kd) bool: the gap is shrinking
    static_alpha: np.ndarray  # (n,) direction of the static repulsion F
    static_clear: np.ndarray  # (n,) bool: no static obstacle in view
    dynamic_alpha: np.ndarray | None = None  # (n,) direction of the repulsion from predicted robots
    dynamic_clear: np.ndarray | None = None  # (n,) bool: no robot in view

    @property
    def n(self) -> int:
        return len(self.speed)


def stack_observations(observations: Mapping[str, Any], names: Sequence[str], size: int,
                       fallback: Mapping[str, Any] | None = None) -> np.ndarray:
    """Rows of ``observations[name]`` for ``names`` as one ``(n, size)`` float32 array.

    A name missing from ``observations`` takes its row from ``fallback`` (used for a robot whose next
    observation is absent: a terminal step needs none). Wrong widths raise ``ValueError``.
    """
    if not names:
        return np.zeros((0, size), np.float32)
    try:
        rows = [observations[a] if a in observations else fallback[a] for a in names]
        x = np.asarray(rows, dtype=np.float32)
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"observations must be arrays of width {size} for agents {list(names)}: {err}") \
            from err
    if x.ndim != 2 or x.shape[1] != size:
        raise ValueError(f"observations must have width {size}, got array of shape {x.shape}")
    if not np.isfinite(x).all():
        bad = [names[i] for i in np.flatnonzero(~np.isfinite(x).all(axis=1))]
        raise ValueError(f"observations of agents {bad} contain NaN or inf")
    return x


class FeatureExtractor:
    """Computes :class:`Features` from stacked observations.

    ``dynamic_neighbors`` nearest robots (at least one, where the env senses any) are described;
    ``predict_steps`` is the look-ahead of the dynamic repulsion; ``want_dynamic_prior`` skips that
    repulsion when no strategy uses it.
    """

    def __init__(self, geometry: SensorGeometry, dynamic_neighbors: int, predict_steps: float,
                 want_dynamic_prior: bool) -> None:
        self.g = geometry
        lay = geometry.layout
        sl = lay.slices
        # at least the nearest robot: the coordinator's danger level reads it
        self.kd = min(max(dynamic_neighbors, 1), lay.k_neighbors)
        self.k_all = lay.k_neighbors
        self.want_dynamic_prior = bool(want_dynamic_prior) and lay.k_neighbors > 0
        self.predict = float(predict_steps)
        self._ranges, self._kinds = sl["ranges"], sl["hit_kind"]
        self._heading, self._speed, self._goal = sl["heading"], sl["speed"], sl["goal"]
        self._nb, self._mask = sl["neighbors"], sl["neighbor_mask"]
        ang = np.asarray(geometry.ray_angles)
        # the unit vector pointing from each ray's hit back towards the robot (away from the obstacle)
        self._away = -np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (R, 2)
        self._inv_range = 1.0 / geometry.max_range

    def __call__(self, x: np.ndarray) -> Features:
        g = self.g
        n = len(x)
        ranges = x[:, self._ranges] * np.float32(g.max_range)  # (n, R) world units
        ranges[x[:, self._kinds] == HIT_ROBOT] = g.max_range
        # static repulsion: weight 1/d - 1/max_range of each ray that sees something
        w = 1.0 / np.maximum(ranges, g.d_min) - self._inv_range  # (n, R), 0 where clear
        np.maximum(w, 0.0, out=w)
        f = w @ self._away  # (n, 2)
        static_clear = ~(w > 0).any(axis=1)
        ys = [x[:, self._heading.start + 1], x[:, self._goal.start + 1], f[:, 1]]
        xs = [x[:, self._heading.start], x[:, self._goal.start], f[:, 0]]
        kd = self.kd
        nb = x[:, self._nb].reshape(n, self.k_all, 4) if self.k_all else None
        mask = x[:, self._mask] > 0.5 if self.k_all else np.zeros((n, 0), bool)
        if kd:
            ys.append(nb[:, :kd, 1])
            xs.append(nb[:, :kd, 0])
        dyn_f = None
        if self.want_dynamic_prior:
            scale = self.predict * g.step_length / g.neighbor_range
            pred = nb[:, :, :2] + scale * nb[:, :, 2:]  # (n, k, 2) predicted positions / neighbor_range
            dist = np.sqrt((pred * pred).sum(-1)) * g.neighbor_range  # (n, k) world units
            gap = np.maximum(dist - 2 * g.radius, g.d_min)
            wd = np.where(mask, 1.0 / gap - 1.0 / g.neighbor_range, 0.0)
            np.maximum(wd, 0.0, out=wd)
            unit = pred / np.maximum(dist / g.neighbor_range, 1e-9)[..., None]
            dyn_f = -(wd[..., None] * unit).sum(1)  # (n, 2)
            ys.append(dyn_f[:, 1])
            xs.append(dyn_f[:, 0])
        angles = np.arctan2(np.column_stack(ys), np.column_stack(xs))  # (n, 3 + kd [+1])
        if kd:
            rel = nb[:, :kd]
            nb_dist = np.sqrt(rel[..., 0] ** 2 + rel[..., 1] ** 2) * g.neighbor_range
            closing = (rel[..., 0] * rel[..., 2] + rel[..., 1] * rel[..., 3]) < 0
            nb_mask = mask[:, :kd]
            nb_dist = np.where(nb_mask, nb_dist, g.neighbor_range)
            nb_bearing = angles[:, 3:3 + kd]
        else:
            nb_mask = np.zeros((n, 0), bool)
            nb_dist = nb_bearing = np.zeros((n, 0))
            closing = nb_mask
        feats = Features(
            ranges=ranges, speed=x[:, self._speed.start], heading=angles[:, 0],
            goal_bearing=angles[:, 1], goal_dist=x[:, self._goal.start + 2] * g.diagonal,
            nb_mask=nb_mask, nb_bearing=nb_bearing, nb_dist=nb_dist, nb_closing=closing & nb_mask,
            static_alpha=angles[:, 2], static_clear=static_clear)
        if dyn_f is not None:
            feats.dynamic_alpha = angles[:, -1]
            feats.dynamic_clear = ~mask.any(axis=1) if mask.shape[1] else np.ones(n, bool)
            feats.dynamic_clear |= ~(np.abs(dyn_f) > 0).any(axis=1)
        return feats
