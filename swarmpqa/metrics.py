"""Per-robot period metrics: success, contact partner, steps, path length vs shortest path, separation.

A :class:`PeriodTracker` accumulates, for every robot, what happens between the start of its period
(reset, or a new goal in lifelong mode) and its end (goal, collision, timeout), and turns that into the
``infos[agent]["metrics"]`` dict.
"""

from __future__ import annotations

import math

import numpy as np

from swarmpqa.world.freespace import FreeSpace

OUTCOMES = ("goal", "collision", "timeout")


class PeriodTracker:
    """Running statistics of each robot's current period."""

    def __init__(self, n: int) -> None:
        self.n = n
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

    def record(self, index: np.ndarray, moved: np.ndarray, gaps: np.ndarray) -> None:
        """``moved`` (m,) distance flown this step; ``gaps`` (m,) nearest rim-to-rim robot gap."""
        self.steps[index] += 1
        self.path_length[index] += moved
        self.min_separation[index] = np.minimum(self.min_separation[index], gaps)

    def finish(self, i: int, outcome: str, partner: str | None, free: FreeSpace) -> dict:
        """The metrics dict of robot ``i``'s finished period."""
        shortest = free.shortest_path(self.starts[i], self.goals[i])
        flown = float(self.path_length[i])
        efficiency = shortest / flown if outcome == "goal" and flown > 0 and math.isfinite(shortest) else float("nan")
        return {
            "success": outcome == "goal",
            "outcome": outcome,
            "partner": partner,
            "steps": int(self.steps[i]),
            "path_length": flown,
            "shortest_path": float(shortest),
            "path_efficiency": float(min(efficiency, 1.0)) if math.isfinite(efficiency) else float("nan"),
            "min_separation": float(self.min_separation[i]),
            "start": [float(v) for v in self.starts[i]],
            "goal": [float(v) for v in self.goals[i]],
        }
