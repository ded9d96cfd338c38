"""Which actions each behaviour may choose, for the whole swarm at once (:class:`ActionRules`).

The rules, in the order they apply (``LayeredQConfig`` names them):

* ``shield`` -- the one-step safety filter of :mod:`swarmpqa.learning.shield` removes every action whose
  move would bring the robot within ``d_min`` of a sensed point;
* ``turnaround`` -- the avoidance behaviours take the half turn (the paper's -180) only where PQA's case
  2 applies, i.e. the behaviour's repulsion points straight back within ``turnaround_deg``
  (``dead_ahead``), or where no forward action is safe; ``any`` allows it everywhere. A half turn
  anywhere else swaps the robot's view for the unseen space behind it: the front readings clear, eq. 1
  pays 0, and a learner that may always turn around learns to do it in front of every obstacle, then
  turns back to its goal and loops;
* ``goal_max_turn_deg`` -- goal approach steers by at most this angle (the half turn is an avoidance
  manoeuvre).

A rule that would leave a behaviour no action at all gives way (the shield first): every row of
:meth:`ActionRules.allowed` has at least one allowed action. The same masks serve the selection (the
strategies draw among the allowed actions) and the learning (the bootstrap ``max`` of a behaviour runs
over the actions it may take in the next state), so a behaviour's Q-values are the values of the
policy it can follow.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from swarmpqa.learning.config import LayeredQConfig
from swarmpqa.learning.features import SensorGeometry
from swarmpqa.learning.shield import Shield, reversing


class ActionRules:
    """The allowed actions ``(n, B, A)`` of every behaviour (see the module docstring).

    ``columns`` are the feature columns of :class:`~swarmpqa.learning.features.FeatureExtractor` (the
    repulsion directions and the "nothing in view" readings decide PQA's case 2).
    """

    def __init__(self, config: LayeredQConfig, geometry: SensorGeometry, columns: dict[str, int]) -> None:
        self.behaviours = config.behaviours
        turns = np.asarray(geometry.turn_angles, dtype=float)
        self.n_actions = len(turns)
        self.shield = Shield(geometry) if config.shield else None
        self.back = reversing(turns)  # (A,)
        self.forward = ~self.back
        wrapped = np.abs((turns + math.pi) % (2 * math.pi) - math.pi)
        goal_ok = wrapped <= math.radians(config.goal_max_turn_deg) + 1e-9
        self.goal_turns = goal_ok if goal_ok.any() else np.ones_like(goal_ok)
        self.any_turnaround = config.turnaround == "any"
        self._window = math.radians(config.turnaround_deg) / (2 * math.pi) + 1e-12  # in turns
        self._max_range = geometry.max_range
        self._geometry = geometry
        self._cols = columns
        self._index = {b: i for i, b in enumerate(self.behaviours)}

    def kernel_params(self) -> dict[str, Any]:
        """The rules' part of the context kernel's ``ContextParams``: the shield's (without a shield the same
        geometry, unused but for its shape, and ``shield=False``), the turnaround rule and window, and the
        forward and goal-approach turns."""
        shield = self.shield if self.shield is not None else Shield(self._geometry)
        return dict(shield.kernel_params(), shield=self.shield is not None, any_turnaround=bool(self.any_turnaround),
                    window=float(self._window), is_forward=np.ascontiguousarray(self.forward, bool),
                    is_goal_turn=np.ascontiguousarray(self.goal_turns, bool))

    def safe(self, x: np.ndarray) -> np.ndarray:
        """``(n, A)``: the shield's safe actions (all, without a shield)."""
        if self.shield is None:
            return np.ones((len(x), self.n_actions), bool)
        return self.shield.safe(x)

    def _dead_ahead(self, values: np.ndarray, behaviour: str) -> np.ndarray:
        """``(n,)``: PQA's case 2 for the behaviour's repulsion (straight back within the window)."""
        c = self._cols
        if behaviour == "static":
            turn, seen = values[:, c["static_turn"]], values[:, c["front_range"]] < self._max_range
        elif "dynamic_turn" in c:
            turn, seen = values[:, c["dynamic_turn"]], values[:, c["nb_present0"]] > 0.5
        else:
            return np.zeros(len(values), bool)
        return seen & (np.abs(turn - 0.5) <= self._window)

    def allowed(self, x: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(allowed, goal_safe)``: ``(n, B, A)`` allowed actions per behaviour, and ``(n,)`` whether goal
        approach has an action the shield lets through (else the coordinator should not pick it)."""
        n, a = len(x), self.n_actions
        safe = self.safe(x)
        fwd_safe = safe & self.forward
        stuck = ~fwd_safe.any(axis=1)  # no forward move is safe: the half turn is the way out
        out = np.empty((n, len(self.behaviours), a), bool)
        goal_safe = np.ones(n, bool)
        for j, b in enumerate(self.behaviours):
            if b == "goal":
                m = safe & self.goal_turns
                goal_safe = m.any(axis=1)
                base = np.broadcast_to(self.goal_turns, (n, a))
            else:
                may_turn = stuck if self.any_turnaround else stuck | self._dead_ahead(values, b)
                turn_ok = self.forward | (may_turn[:, None] | self.any_turnaround)
                m = safe & turn_ok
                base = np.broadcast_to(turn_ok, (n, a))
            empty = ~m.any(axis=1)
            if empty.any():  # the shield gives way, then the rule
                m[empty] = base[empty]
                still = ~m.any(axis=1)
                m[still] = True
            out[:, j] = m
        return out, goal_safe
