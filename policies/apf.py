"""Artificial potential field (APF): attraction to the goal, repulsion from what the sensors see.

The policy uses **only the observation** (no env state), so it is a fair, non-privileged baseline:

* attraction: a unit vector towards the goal bearing (``goal`` slice), scaled by ``k_att``;
* repulsion from every sonar hit on a wall or obstacle closer than ``influence``: Khatib's gradient
  ``k_rep * (1/rho - 1) / rho**2`` with ``rho = distance / influence``, pointing away from the ray;
* repulsion from every observed neighbour (``neighbors`` slice), at the place it will be after
  ``predict`` steps at its observed relative velocity, with the same form (``k_robot``,
  ``robot_influence``) over the rim-to-rim gap;
* the summed force's direction (robot frame) is mapped to the nearest of the discrete turn angles,
  except that a reversing action (|turn| > 90 degrees, the paper's -180) is taken only when the force
  points back within ``reverse_cone`` degrees of straight behind (the paper's 165-195 degree case) and
  never twice in a row: with front-only sensors two reversals in a row just swap between two places.

A *safety filter* first drops actions whose one-step move would end within ``margin`` of a sonar hit
(sector check between the two front rays around the new heading: the rays within 90 degrees of the
heading, ``layout.front_rays``, so rear rays such as the ``"paper"`` sensor layout's never bracket a
forward move; headings outside the front rays' arc are not checked) or of a neighbour's predicted position;
when every action is unsafe the filter is ignored. APF has the classical local minima (a goal behind
a concave obstacle); ``noise`` (radians, standard deviation, 0.2 by default; 0 makes the policy
deterministic) jitters the force direction to escape them and draws from the policy's own generator
(10 seeded maps, 8 robots, 1000 steps: at 20 % density 48 % of the robots reach their goal without
noise and 84 % with 0.2; at 10 %, 84 % and 95 %). Everything is batched over the live agents.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from policies.common import (
    check_config,
    check_seed,
    env_config,
    live_only,
    obs_layout,
    save_config,
    stack,
    turn_angles,
    wrap_angle,
)
from swarmpqa import libm
from swarmpqa import validation as check
from swarmpqa.codes import HIT_NOTHING, HIT_ROBOT
from swarmpqa.layout import ObsLayout
from swarmpqa.policy import PolicyBase


@dataclass(frozen=True)
class APFConfig:
    """Gains and distances of the potential field (distances in world units, ``None`` = from the env).

    ``influence`` defaults to the env's ``d_max`` (the paper's influence distance), ``margin`` to its
    ``d_min``; ``robot_influence`` defaults to twice ``influence`` because robots move.
    """

    k_att: float = 1.0
    k_rep: float = 0.5
    k_robot: float = 0.5
    influence: float | None = None
    robot_influence: float | None = None
    margin: float | None = None
    predict: float = 1.0
    noise: float = 0.2
    reverse_cone: float = 15.0
    safety: bool = True

    def __post_init__(self) -> None:
        check.each(self, "apf", ("k_att", "k_rep", "k_robot", "predict", "noise", "reverse_cone"), check.number, lo=0)
        check.each(self, "apf", ("influence", "robot_influence", "margin"), check.number, lo=0, lo_open=True,
                   optional=True)
        check.each(self, "apf", ("safety",), check.boolean)

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> APFConfig:
        return check.from_options(cls, "apf", options)


def _gradient(dist: np.ndarray, influence: float, gain: float) -> np.ndarray:
    """Khatib repulsion magnitude at ``dist`` (0 beyond ``influence``); finite at contact."""
    rho = np.clip(dist / influence, 0.05, None)
    return np.where(rho < 1.0, gain * (1.0 / rho - 1.0) / rho**2, 0.0)


class APFPolicy(PolicyBase):
    """Potential-field controller for every live agent (see the module docstring)."""

    def __init__(self, layout: ObsLayout, turn: np.ndarray, radius: float, step_length: float,
                 neighbor_range: float, d_min: float, d_max: float, config: APFConfig | None = None,
                 seed: int | None = None, env: Any = None) -> None:
        self.env = env  # only to skip agents that left env.agents; the field uses the observation alone
        self.config = config or APFConfig()
        self.layout = layout
        self.turn = np.asarray(turn, dtype=float)                      # (n_actions,)
        self.radius, self.step_length, self.neighbor_range = float(radius), float(step_length), float(
            neighbor_range)
        c = self.config
        self.influence = float(c.influence if c.influence is not None else d_max)
        self.robot_influence = float(c.robot_influence if c.robot_influence is not None
                                     else 2 * self.influence)
        self.margin = float(c.margin if c.margin is not None else d_min)
        self.rays = np.asarray(layout.ray_angles, dtype=float)        # (n_rays,)
        self.front = np.asarray(layout.front_rays, dtype=np.int64)     # (n_front,) bracket the safety check
        self.reverse = np.abs(wrap_angle(self.turn)) > math.pi / 2     # (n_actions,) reversing actions
        self._reversed: set[str] = set()                               # agents that reversed last step
        self.seed(seed)

    def seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(check_seed(seed))

    # ------------------------------------------------------------------------------- the field
    def force(self, obs: np.ndarray) -> np.ndarray:
        """Summed force per agent in the robot frame (x ahead, y left). ``(n, D) -> (n, 2)``."""
        c, p = self.config, self.layout.split(obs)
        goal = p["goal"][:, :2].astype(float)                                   # (n, 2) cos, sin
        norm = np.linalg.norm(goal, axis=1, keepdims=True)
        f = c.k_att * goal / np.where(norm > 0, norm, 1.0)
        dist = p["ranges"] * self.layout.max_range                              # (n, n_rays) rim
        kind = np.rint(p["hit_kind"])
        static = kind != HIT_NOTHING
        if self.layout.k_neighbors > 0:
            static &= kind != HIT_ROBOT                     # robots are taken from the neighbour slots
        mag = np.where(static, _gradient(dist, self.influence, c.k_rep), 0.0)   # (n, n_rays)
        f -= np.stack([mag @ np.cos(self.rays), mag @ np.sin(self.rays)], axis=1)
        if self.layout.k_neighbors > 0:
            rel, mask = self._neighbors(p)                                      # (n, k, 2), (n, k)
            centre = np.linalg.norm(rel, axis=2)
            gap = centre - 2 * self.radius
            mag = np.where(mask, _gradient(gap, self.robot_influence, c.k_robot), 0.0)
            unit = rel / np.where(centre > 1e-9, centre, 1.0)[..., None]
            f -= np.einsum("nk,nkd->nd", mag, unit)
        return f

    def _neighbors(self, parts: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        nb = parts["neighbors"].astype(float)                                   # (n, k, 4)
        rel = nb[..., :2] * self.neighbor_range + self.config.predict * nb[..., 2:] * self.step_length
        return rel, parts["neighbor_mask"] > 0.5

    def safe_actions(self, obs: np.ndarray) -> np.ndarray:
        """Bool mask ``(n, n_actions)``: the one-step move keeps ``margin`` from all that is seen."""
        p = self.layout.split(obs)
        n = obs.shape[0]
        heading = self.turn[None, :].repeat(n, 0)                               # (n, A)
        rays = self.rays[self.front]                                            # (F,) sorted, right to left
        dist = p["ranges"][:, self.front] * self.layout.max_range               # (n, F)
        need = self.step_length + self.margin
        ok = np.ones_like(heading, dtype=bool)
        if len(rays) > 1:
            # free distance along each new heading: the smaller reading of the two bracketing rays
            inside = (heading >= rays[0]) & (heading <= rays[-1])
            hi = np.clip(np.searchsorted(rays, heading), 1, len(rays) - 1)
            free = np.minimum(np.take_along_axis(dist, hi - 1, 1), np.take_along_axis(dist, hi, 1))
            ok &= ~inside | (free > need)
        elif len(rays) == 1:
            ok &= ~(np.abs(heading - rays[0]) < 1e-9) | (dist[:, :1] > need)
        if self.layout.k_neighbors > 0:
            rel, mask = self._neighbors(p)
            moved = self.step_length * np.stack([np.cos(self.turn), np.sin(self.turn)], 1)  # (A, 2)
            gap = np.linalg.norm(rel[:, None, :, :] - moved[None, :, None, :], axis=3)     # (n, A, k)
            ok &= ~np.any(mask[:, None, :] & (gap < 2 * self.radius + self.margin), axis=2)
        return ok

    # ------------------------------------------------------------------------------- protocol
    def act(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> dict[str, int]:
        names, obs = stack(live_only(self.env, observations))
        if not names:
            return {}
        f = self.force(obs)
        want = libm.arctan2(f[:, 1], f[:, 0])                                   # (n,)
        if self.config.noise > 0:
            want = want + self._rng.normal(0.0, self.config.noise, size=want.shape)
        dist = np.abs(wrap_angle(self.turn[None, :] - want[:, None]))           # (n, A)
        ok = self.safe_actions(obs) if self.config.safety else np.ones_like(dist, dtype=bool)
        # reverse only for a force from dead ahead, never twice in a row, unless nothing else is safe
        behind = np.abs(wrap_angle(want - math.pi)) <= math.radians(self.config.reverse_cone)
        again = np.array([a in self._reversed for a in names])
        may_reverse = (behind & ~again)[:, None] | ~(ok & ~self.reverse[None, :]).any(axis=1, keepdims=True)
        ok &= ~self.reverse[None, :] | may_reverse
        ok[~ok.any(axis=1)] = True
        choice = np.argmin(np.where(ok, dist, np.inf), axis=1)
        self._reversed = {a for a, i in zip(names, choice) if self.reverse[i]}
        return {a: int(i) for a, i in zip(names, choice)}

    def reset(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> None:
        self._reversed = set()

    def save(self, path: str | Path) -> None:
        save_config(path, "apf", self.config)

    def load(self, path: str | Path) -> None:
        """Read the gains written by :meth:`save`; they must match this policy's (it learns nothing)."""
        check_config(path, "apf", self.config)


def make(env: Any, seed: int | None = None, **options: Any) -> APFPolicy:
    """Build an :class:`APFPolicy` for ``env``; ``options`` are :class:`APFConfig` fields."""
    cfg = env_config(env)
    return APFPolicy(obs_layout(env), turn_angles(env), cfg.robot.radius, cfg.robot.step_length,
                     cfg.sensors.neighbor_range, cfg.sensors.d_min, cfg.sensors.d_max,
                     APFConfig.from_options(options), seed=seed, env=env)
