"""Per-robot period metrics: success, contact partner, steps, path length vs shortest path, separation.

A :class:`PeriodTracker` accumulates, for every robot, what happens between the start of its period
(reset, or a new goal in lifelong mode) and its end (goal, collision, timeout), and turns that into the
``infos[agent]["metrics"]`` dict.
"""

from __future__ import annotations

import math

import numpy as np

from swarmpqa.world.freespace import FreeSpace


class PeriodTracker:
    """Running statistics of each robot's current period.

    ``goal_radius`` is the arrival distance: a robot stops as soon as it is that close to its goal, so
    the shortest flight it could have made is the shortest path minus ``goal_radius``, and
    ``path_efficiency`` compares the flown path with that. With the default 0 the efficiency is the
    full start-to-goal path over the flown one, which overstates it by about ``goal_radius / flown``
    (1.33 for a straight 40-unit period with the default 10-unit goal radius).
    """

    def __init__(self, n: int, goal_radius: float = 0.0) -> None:
        if not (math.isfinite(goal_radius) and goal_radius >= 0):
            raise ValueError(f"goal_radius must be a finite number >= 0, got {goal_radius!r}")
        self.n = n
        self.goal_radius = float(goal_radius)
        self.steps = np.zeros(n, dtype=np.int64)
        self.path_length = np.zeros(n)
        self.min_separation = np.full(n, np.inf)
        self.starts = np.zeros((n, 2))
        self.goals = np.zeros((n, 2))

    def begin(self, index: np.ndarray, starts: np.ndarray, goals: np.ndarray) -> None:
        self.steps[index] = 0
        self.path_length[index] = 0.0
        self.min_separation[index] = np.inf
        self.starts[index] = starts
        self.goals[index] = goals

    def record_separation(self, index: np.ndarray, gaps: np.ndarray) -> None:
        """Fold this step's nearest rim-to-rim robot gaps (m,) into the running minimum."""
        self.min_separation[index] = np.minimum(self.min_separation[index], gaps)

    def record(self, index: np.ndarray, moved: np.ndarray, gaps: np.ndarray) -> None:
        """``moved`` (m,) distance flown this step; ``gaps`` (m,) nearest rim-to-rim robot gap.

        The env advances ``steps`` and ``path_length`` inside its compiled motion pass and calls only
        :meth:`record_separation`; this is the same bookkeeping for callers without that pass.
        """
        self.steps[index] += 1
        self.path_length[index] += moved
        self.record_separation(index, gaps)

    def finish(self, i: int, outcome: str, partner: str | None, free: FreeSpace) -> dict:
        """The metrics dict of robot ``i``'s finished period.

        Undefined values are ``None`` (not NaN, so infos compare equal and serialise to JSON):
        ``shortest_path`` when the goal is unreachable on the grid, ``path_efficiency`` unless the
        robot reached its goal, ``min_separation`` when no other robot came within sensing range.
        ``path_efficiency`` = (shortest grid path - ``goal_radius``) / path flown; the grid path
        overestimates the true geodesic by up to ~8 %, so values slightly above 1 are possible for
        near-straight flights.
        """
        shortest = free.shortest_path(self.starts[i], self.goals[i])
        flown = float(self.path_length[i])
        ok = outcome == "goal" and flown > 0 and math.isfinite(shortest)
        sep = float(self.min_separation[i])
        return {
            "success": outcome == "goal",
            "outcome": outcome,
            "partner": partner,
            "steps": int(self.steps[i]),
            "path_length": flown,
            "shortest_path": float(shortest) if math.isfinite(shortest) else None,
            "path_efficiency": max(shortest - self.goal_radius, 0.0) / flown if ok else None,
            "min_separation": sep if math.isfinite(sep) else None,
            "start": [float(v) for v in self.starts[i]],
            "goal": [float(v) for v in self.goals[i]],
        }
