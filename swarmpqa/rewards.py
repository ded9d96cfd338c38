"""Named reward terms, computed for all robots at once.

Each term is a ``(m,)`` array over the robots that acted this step; the env reports every term in
``infos[agent]["reward_terms"]`` and mixes them into the scalar reward with ``config.rewards.weights``.

* ``static``  -- the paper's eq. (1) on the wall/obstacle readings: -1 when a reading is at or below
  ``d_min`` or the robot touched a wall/obstacle; ``-k * sum(1/d_i)`` over readings in
  ``(d_min, d_max]`` with ``k = d_min / n_rays`` (so the value lies in [-1, 0)); 0 when no reading is
  within ``d_max``.
* ``dynamic`` -- the same form on the gaps to other robots (robot readings and neighbour rim gaps);
  -1 on robot contact.
* ``goal``    -- progress towards the goal this step in step lengths, clipped to [-1, 1]; ``arrival``
  on arrival.
* ``task``    -- ``arrival`` on arrival, ``collision`` on a contact, else ``step_cost``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmpqa.config import SwarmConfig
from swarmpqa.layout import HIT_OBSTACLE, HIT_ROBOT, HIT_WALL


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


def eq1(distances: np.ndarray, d_min: float, d_max: float, k: float) -> np.ndarray:
    """The paper's eq. (1) per row of ``distances`` (m, R): -1, -k*sum(1/d) in band, or 0."""
    collide = (distances <= d_min).any(axis=1)
    band = (distances > d_min) & (distances <= d_max)
    inv = np.where(band, 1.0 / np.maximum(distances, d_min), 0.0).sum(axis=1)
    return np.where(collide, -1.0, -k * inv)


class RewardTerms:
    """Computes the four named terms from a :class:`StepOutcome`."""

    names = ("static", "dynamic", "goal", "task")

    def __init__(self, config: SwarmConfig) -> None:
        self.config = config
        s = config.sensors
        self.d_min, self.d_max = s.d_min, s.d_max
        self.k = s.d_min / s.n_rays
        self.k_dyn = s.d_min / max(s.n_rays + s.k_neighbors, 1)
        self.step = config.robot.step_length

    def __call__(self, out: StepOutcome) -> dict[str, np.ndarray]:
        r = self.config.rewards
        is_static = (out.kinds == HIT_WALL) | (out.kinds == HIT_OBSTACLE)
        static_d = np.where(is_static, out.ranges, np.inf)
        static = np.where(out.hit_static, -1.0, eq1(static_d, self.d_min, self.d_max, self.k))
        robot_d = np.concatenate([np.where(out.kinds == HIT_ROBOT, out.ranges, np.inf), out.nb_gap], axis=1)
        dynamic = np.where(out.hit_robot, -1.0, eq1(robot_d, self.d_min, self.d_max, self.k_dyn))
        progress = np.clip((out.dist_before - out.dist_after) / self.step, -1.0, 1.0)
        goal = np.where(out.arrived, r.arrival, progress)
        crashed = out.hit_static | out.hit_robot
        task = np.where(out.arrived, r.arrival, np.where(crashed, r.collision, r.step_cost))
        return {"static": static, "dynamic": dynamic, "goal": goal, "task": task}

    def scalar(self, terms: dict[str, np.ndarray]) -> np.ndarray:
        """The weighted sum of the terms (config.rewards.weights)."""
        total = np.zeros_like(terms["task"])
        for name, w in self.config.rewards.weight_map.items():
            total = total + w * terms[name]
        return total
