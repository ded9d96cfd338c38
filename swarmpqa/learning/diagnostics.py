"""What the layered learner does while it flies: a probe that counts, per step, who drives and how it ends.

Attach a :class:`Probe` to a learner (``agent.probe = Probe()``) and it records, from the learner's own
hooks (``on_act`` after every selection, ``on_learn`` after every transition), without changing a single
decision or update:

* **active behaviour** -- robot-steps driven by each behaviour (static, dynamic, goal);
* **coordinator switches** -- how often a robot's driving behaviour differs from its previous step's
  (per robot-step; a coordinator that dithers hands control back and forth every few steps);
* **who drove when a period ended** -- the behaviour active at each robot's last step, per outcome
  (``goal``, ``collision``, ``timeout``; seen by ``on_learn`` in training, given by the episode runner
  through :meth:`Probe.end_episode` in an evaluation without learning): a learner that times out under
  goal approach loops towards the goal, one that times out under static avoidance circles an obstacle;
* **state-visit coverage** and **Q convergence** -- read from the tables by :meth:`Probe.tables`: the share
  of each behaviour's states ever visited, and the mean absolute change of the visited Q-values since the
  previous call (a learner still moving its values has not converged).

Counts accumulate until :meth:`Probe.clear`; :meth:`Probe.summary` turns them into one flat dict of
numbers for a report's table. The probe holds no generator and never touches the learner's state.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from swarmpqa.codes import OUTCOMES


class Probe:
    """Counters of one learner's flight (see the module docstring)."""

    def __init__(self) -> None:
        self._q_ref: np.ndarray | None = None
        self.clear()

    def clear(self) -> None:
        """Forget the step counters (the reference of :meth:`tables` stays)."""
        self.active: dict[str, int] = {}
        self.switches = 0
        self.robot_steps = 0
        self.ended: dict[str, dict[str, int]] = {o: {} for o in OUTCOMES}
        self._last: dict[str, str] = {}
        self._driving: dict[str, str] = {}

    # ------------------------------------------------------------------ hooks called by the learner
    def on_act(self, agent: Any, ctx: Any, behaviour: np.ndarray, actions: np.ndarray) -> None:
        names = agent.behaviours
        for robot, b in zip(ctx.names, behaviour.tolist()):
            name = names[b]
            self.active[name] = self.active.get(name, 0) + 1
            prev = self._last.get(robot)
            if prev is not None and prev != name:
                self.switches += 1
            self._last[robot] = name
            self._driving[robot] = name
        self.robot_steps += len(behaviour)

    def on_learn(self, agent: Any, names: list[str], infos: Mapping[str, dict], done: np.ndarray) -> None:
        for robot, d in zip(names, done.tolist()):
            outcome = (infos.get(robot) or {}).get("outcome")
            if outcome in self.ended and robot in self._driving:
                counts = self.ended[outcome]
                b = self._driving[robot]
                counts[b] = counts.get(b, 0) + 1
            if d:  # the robot's period is over: its next step starts a new one
                self._last.pop(robot, None)

    def end_episode(self, outcomes: Mapping[str, str | None]) -> None:
        """Attribute each robot's episode outcome to the behaviour that drove its last step: for flights
        without ``learn`` calls (a greedy evaluation), where :meth:`on_learn` never sees the outcomes."""
        for robot, outcome in outcomes.items():
            if outcome in self.ended and robot in self._driving:
                counts = self.ended[outcome]
                b = self._driving[robot]
                counts[b] = counts.get(b, 0) + 1
        self._last.clear()
        self._driving.clear()

    # ------------------------------------------------------------------ reading
    def tables(self, agent: Any) -> dict[str, float]:
        """Coverage of each behaviour's states and the mean |change| of visited Q-values since the last call.

        Coverage counts a state as visited when any action of it was updated in any table (robot).
        """
        q = agent.qtable
        visits = q.n  # (tables, states, actions)
        out: dict[str, float] = {}
        layer = agent.layer
        for b, name in enumerate(agent.behaviours):
            lo = int(layer.offsets[b])
            hi = lo + layer.discretisers[b].n_states
            seen = visits[:, lo:hi].sum(axis=(0, 2)) > 0
            out[f"coverage_{name}"] = float(seen.mean())
        values = q.q.astype(np.float64, copy=True)
        if self._q_ref is not None and self._q_ref.shape == values.shape:
            touched = visits > 0
            out["q_change"] = (float(np.abs(values - self._q_ref)[touched].mean()) if touched.any()
                               else float("nan"))
        else:
            out["q_change"] = float("nan")
        self._q_ref = values
        return out

    def summary(self) -> dict[str, float]:
        """The step counters as shares: ``active_<b>`` of robot-steps, ``switches_per_step``, and for each
        outcome ``<outcome>_under_<b>`` (share of that outcome's robot-periods that ended under ``b``)."""
        steps = max(self.robot_steps, 1)
        out: dict[str, float] = {"robot_steps": float(self.robot_steps),
                                 "switches_per_step": self.switches / steps if self.robot_steps else float("nan")}
        for name, c in sorted(self.active.items()):
            out[f"active_{name}"] = c / steps
        for outcome, counts in self.ended.items():
            total = sum(counts.values())
            out[f"{outcome}s"] = float(total)
            for name, c in sorted(counts.items()):
                out[f"{outcome}_under_{name}"] = c / total
        return out
