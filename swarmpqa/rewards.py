"""Named reward terms, computed for all robots that acted in one compiled pass.

Each term is a ``(m,)`` column over the robots that acted this step; the env reports every term in
``infos[agent]["reward_terms"]`` and mixes them into the scalar reward with ``config.rewards.weights``.

* ``static``  -- the paper's eq. (1) on the wall/obstacle readings of the *front* rays
  (``config.sensors.front_rays``, the rays within 90 degrees of the heading, as the paper sums over the
  readings in the 180 degrees in front): -1 when such a reading is at or below ``d_min`` or the robot
  touched a wall/obstacle; ``-k * sum(1/d_i)`` over front readings in ``(d_min, d_max]`` with
  ``k = d_min / n_front`` (so the value lies in [-1, 0)); 0 when no front reading is within ``d_max``.
  Rear rays (sensor layout ``"paper"``) feed the observation, not this term. With the default layout
  (7 rays over the front 180 degrees) every ray is a front ray.
* ``dynamic`` -- the same form on the gaps to other robots (front robot readings and neighbour rim gaps,
  with ``k = d_min / (n_front + k_neighbors)``); -1 on robot contact.
* ``goal``    -- progress towards the goal this step in step lengths, clipped to [-1, 1]; ``arrival``
  on arrival.
* ``task``    -- ``arrival`` on arrival, ``collision`` on a contact, else ``step_cost``.

:func:`eq1` is the plain numpy form of eq. (1), the reference the compiled kernel is tested against.
A different reward set is a class with the same ``names`` / ``__call__`` and is passed to the env.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from swarmpqa._records import plain
from swarmpqa._step_kernels import weighted_sum
from swarmpqa.codes import HIT_OBSTACLE, HIT_ROBOT, HIT_WALL
from swarmpqa.config import SwarmConfig


@dataclass
class StepOutcome:
    """What happened to the robots that acted (rows match the sensor readings' observers)."""

    ranges: np.ndarray  # (m, R) rim distances
    kinds: np.ndarray  # (m, R)
    nb_gap: np.ndarray  # (m, k) rim-to-rim gaps to neighbours, inf where empty
    hit_static: np.ndarray  # (m,) touched a wall or obstacle
    hit_robot: np.ndarray  # (m,) touched a robot
    arrived: np.ndarray  # (m,)
    dist_before: np.ndarray  # (m,) distance to goal before the step
    dist_after: np.ndarray  # (m,)


class RewardParams(NamedTuple):
    """The constants of the compiled terms (:meth:`RewardTerms.params`)."""

    front: np.ndarray  # (n_front,) int64: the rays the static and dynamic terms sum over
    d_min: float
    d_max: float
    k_static: float
    k_dynamic: float
    step_length: float
    arrival: float
    collision: float
    step_cost: float


def eq1(distances: np.ndarray, d_min: float, d_max: float, k: float,
        front: Sequence[int] | None = None) -> np.ndarray:
    """The paper's eq. (1) per row of ``distances`` (m, R): -1, -k*sum(1/d) in band, or 0.

    ``front`` (column indices, e.g. ``config.sensors.front_rays``) restricts the sum and the collision
    check to those readings; ``None`` uses every column.
    """
    distances = np.asarray(distances, float)
    if front is not None:
        distances = distances[:, np.asarray(front, dtype=np.int64)]
    collide = (distances <= d_min).any(axis=1)
    band = (distances > d_min) & (distances <= d_max)
    inv = np.where(band, 1.0 / np.maximum(distances, d_min), 0.0).sum(axis=1)
    return np.where(collide, -1.0, -k * inv)


@njit(cache=True)
def _terms(ranges, kinds, gaps, hit_static, hit_robot, arrived, dist_before, dist_after, params, out):
    """The four terms (see the module docstring) of every row into ``out`` (m, 4); ``params`` is a
    :class:`RewardParams`."""
    front, d_min, d_max, k_static, k_dynamic, step_length, arrival, collision, step_cost = params
    m = ranges.shape[0]
    for o in range(m):
        s_col, s_sum, d_col, d_sum = False, 0.0, False, 0.0
        for q in front:
            d = ranges[o, q]
            kd = kinds[o, q]
            if kd == HIT_WALL or kd == HIT_OBSTACLE:
                if d <= d_min:
                    s_col = True
                elif d <= d_max:
                    s_sum += 1.0 / d
            elif kd == HIT_ROBOT:
                if d <= d_min:
                    d_col = True
                elif d <= d_max:
                    d_sum += 1.0 / d
        for j in range(gaps.shape[1]):
            d = gaps[o, j]
            if d <= d_min:
                d_col = True
            elif d <= d_max:
                d_sum += 1.0 / d
        out[o, 0] = -1.0 if (s_col or hit_static[o]) else -k_static * s_sum
        out[o, 1] = -1.0 if (d_col or hit_robot[o]) else -k_dynamic * d_sum
        if arrived[o]:
            out[o, 2] = arrival
            out[o, 3] = arrival
        else:
            out[o, 2] = min(max((dist_before[o] - dist_after[o]) / step_length, -1.0), 1.0)
            out[o, 3] = collision if (hit_static[o] or hit_robot[o]) else step_cost


class RewardTerms:
    """Computes the four named terms from a :class:`StepOutcome` as an ``(m, 4)`` array."""

    names = ("static", "dynamic", "goal", "task")

    def __init__(self, config: SwarmConfig) -> None:
        self.config = config
        s = config.sensors
        self.front = np.asarray(s.front_rays, dtype=np.int64)  # (n_front,) the rays eq. (1) sums over
        n_front = len(self.front)
        self.k_static = s.d_min / max(n_front, 1)
        self.k_dynamic = s.d_min / max(n_front + s.k_neighbors, 1)
        w = config.rewards.weight_map
        self.weights = np.array([w.get(n, 0.0) for n in self.names])

    def __call__(self, out: StepOutcome) -> np.ndarray:
        """Columns in :attr:`names` order."""
        res = np.empty((len(out.ranges), len(self.names)))
        _terms(out.ranges, out.kinds, out.nb_gap, out.hit_static, out.hit_robot, out.arrived, out.dist_before,
               out.dist_after, plain(self.params()), res)
        return res

    def params(self) -> RewardParams:
        """The constants of the compiled terms, from this instance's current attributes."""
        c = self.config
        return RewardParams(self.front, float(c.sensors.d_min), float(c.sensors.d_max), float(self.k_static),
                            float(self.k_dynamic), float(c.robot.step_length), float(c.rewards.arrival),
                            float(c.rewards.collision), float(c.rewards.step_cost))

    def scalar(self, terms: np.ndarray) -> np.ndarray:
        """The weighted sum of the terms (``config.rewards.weights``), added in column order.

        Element-wise, not ``terms @ weights``: BLAS may round a row differently depending on how many
        rows it is given, and a robot's reward must not depend on how many worlds step beside it.
        """
        out = np.empty(len(terms))
        weighted_sum(np.ascontiguousarray(terms, float), self.weights, out)
        return out
