"""A one-step safety filter on the observation: which actions keep the robot clear of what it senses.

For every action (turn, then a forward move of ``step_length``) :class:`Shield` predicts the robot's
centre after the move in its own frame and checks it against everything the observation shows:

* every sonar hit on a wall or an obstacle, a point at ``radius + reading`` along its ray: the move is
  unsafe when that point ends closer than ``radius + margin`` to the new centre;
* every observed neighbour at the place it will be after one step at its observed velocity: unsafe when
  the centres end closer than ``2 * radius + margin``.

What no sensor sees (behind a front-only ring, between two rays) counts as free: the filter is only as
good as the observation, the same information a potential-field controller's safety check uses. Rays
that hit a robot are left to the neighbour check (a robot's reading is where it *was*).

The filter is a *shield* in the safe-RL sense: it removes actions before the strategy chooses among the
rest, and the learner's Q-values are learned and bootstrapped over the same allowed sets (see
:mod:`swarmpqa.learning.actions`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from swarmpqa.codes import HIT_NOTHING, HIT_ROBOT
from swarmpqa.learning.features import SensorGeometry


class Shield:
    """Safe actions ``(n, A)`` of stacked observations (see the module docstring).

    ``margin`` is the clearance the move must keep (world units; the env's ``d_min`` by default, the
    reading at which eq. 1 counts a collision).
    """

    def __init__(self, geometry: SensorGeometry, margin: float | None = None) -> None:
        g = geometry
        lay = g.layout
        self.margin = float(g.d_min if margin is None else margin)
        sl = lay.slices
        self._ranges, self._kinds = sl["ranges"], sl["hit_kind"]
        self._nb, self._mask = sl["neighbors"], sl["neighbor_mask"]
        self.k = lay.k_neighbors
        ang = np.asarray(g.ray_angles, dtype=float)
        self._cos, self._sin = np.cos(ang), np.sin(ang)  # (R,)
        turns = np.asarray(g.turn_angles, dtype=float)
        self._px = g.step_length * np.cos(turns)  # (A,) the new centre of each action, robot frame
        self._py = g.step_length * np.sin(turns)
        self.radius, self.max_range = g.radius, g.max_range
        self.neighbor_range, self.step_length = g.neighbor_range, g.step_length
        self._need_static = (g.radius + self.margin) ** 2
        self._need_robot = (2 * g.radius + self.margin) ** 2

    def kernel_params(self) -> dict[str, Any]:
        """The shield's part of the context kernel's ``ContextParams``: the rays' directions, each action's
        new centre and the squared clearances it needs from an obstacle hit and from a robot."""
        f = lambda v: np.ascontiguousarray(v, np.float64)  # noqa: E731
        return dict(shield=True, ray_cos=f(self._cos), ray_sin=f(self._sin), px=f(self._px), py=f(self._py),
                    need_static=float(self._need_static), need_robot=float(self._need_robot))

    def safe(self, x: np.ndarray) -> np.ndarray:
        """``(n, A)`` bool: the actions whose move keeps the clearance from every sensed point."""
        n = len(x)
        kinds = x[:, self._kinds]
        dist = x[:, self._ranges] * self.max_range + self.radius  # (n, R) centre-to-hit distance
        seen = (kinds != HIT_NOTHING) & (kinds != HIT_ROBOT)
        hx = dist * self._cos  # (n, R)
        hy = dist * self._sin
        dx = hx[:, None, :] - self._px[None, :, None]  # (n, A, R)
        dy = hy[:, None, :] - self._py[None, :, None]
        unsafe = ((dx * dx + dy * dy < self._need_static) & seen[:, None, :]).any(axis=2)
        if self.k:
            nb = x[:, self._nb].reshape(n, self.k, 4)
            qx = nb[..., 0] * self.neighbor_range + nb[..., 2] * self.step_length  # (n, k) one step ahead
            qy = nb[..., 1] * self.neighbor_range + nb[..., 3] * self.step_length
            present = x[:, self._mask] > 0.5
            ex = qx[:, None, :] - self._px[None, :, None]  # (n, A, k)
            ey = qy[:, None, :] - self._py[None, :, None]
            unsafe |= ((ex * ex + ey * ey < self._need_robot) & present[:, None, :]).any(axis=2)
        return ~unsafe


def reversing(turn_angles: np.ndarray) -> np.ndarray:
    """``(A,)`` bool: the actions that turn by more than 90 degrees (the paper's -180)."""
    t = (np.asarray(turn_angles, dtype=float) + math.pi) % (2 * math.pi) - math.pi
    return np.abs(t) > math.pi / 2 + 1e-9
