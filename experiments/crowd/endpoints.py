"""The crowd study's pre-registered endpoints, one value per seed (the unit of every interval and test).

Fixed in code before any run, the same for every arm and setting, none relative to another arm:

* **learning efficiency** -- ``auc``: the area under the greedy completion curve over the agent-step grid
  from :data:`~experiments.crowd.spec.EVAL_START` to the budget, on a log2 axis, divided by the axis'
  length (so in [0, 1]; every doubling of experience weighs the same, and the early evaluations, where
  learning happens, count as much as the late ones); ``steps_to_threshold``: the first agent-step count of
  the grid at which greedy completion reaches :data:`THRESHOLD` (a seed that never does is *censored* at
  twice the budget, and the seed's ``censored`` flag says so);
* **online performance** -- where the selection strategy acts: ``online_completion``, the share of the
  training robot-periods (every period of the budget) that reached their goal, and contacts per 1,000
  training agent-steps, with robots (``online_robot_contacts``) and with obstacles and walls
  (``online_static_contacts``);
* **final greedy completion** -- ``final_completion``, the greedy completion at the budget.

A fixed policy (APF, the prior alone) is evaluated once: its curve is flat, so its ``auc`` and
``final_completion`` are that completion, and it has no online endpoints.

Beside them, how the training periods ended (``online_timeouts``, ``online_collisions``: shares of the
training robot-periods), and what makes a setting congested: ``robot_contacts_per_episode`` (robot-robot contacts per
evaluation episode, all its robots together, at the last evaluation) and ``dynamic_share`` (the share of
robot-steps in which dynamic avoidance drove, final evaluation, from the learner's probe).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from experiments.crowd.metrics import SETTING
from experiments.crowd.spec import EVAL_START
from experiments.tables import group_by

THRESHOLD = 0.6  # greedy completion a seed's curve must reach for steps_to_threshold
ENDPOINTS: dict[str, tuple[str, str, tuple[float, float]]] = {  # name: (label, better, range)
    "auc": ("learning efficiency: area under the greedy completion curve (log agent-steps)", "higher", (0.0, 1.0)),
    "online_completion": ("online completion: training robot-periods that reached the goal", "higher", (0.0, 1.0)),
    "final_completion": ("final greedy completion (at the budget)", "higher", (0.0, 1.0)),
    "steps_to_threshold": (f"agent-steps until greedy completion first reaches {THRESHOLD:g} (censored: 2 x budget)",
                           "lower", (0.0, math.inf)),
    "online_robot_contacts": ("robot-robot contacts per 1,000 training agent-steps", "lower", (0.0, math.inf)),
    "online_static_contacts": ("obstacle and wall contacts per 1,000 training agent-steps", "lower", (0.0, math.inf)),
}
PRIMARY = ("auc", "online_completion")  # the primary family: PQA against RA on these, every setting
SECONDARY = ("final_completion", "steps_to_threshold", "online_robot_contacts", "online_static_contacts")
CONGESTION = ("robot_contacts_per_episode", "dynamic_share")


def auc_log(points: Sequence[tuple[float, float]], start: float = EVAL_START) -> float:
    """Normalised area under ``(agent_steps, completion)`` points on a log2 axis from ``start`` on (points
    before ``start`` are left out); one point (a flat curve) is its own value, none is NaN."""
    pts = sorted((float(t), float(c)) for t, c in points if t >= start and c is not None and np.isfinite(c))
    if not pts:
        return math.nan
    x = np.log2([t for t, _ in pts])
    y = np.array([c for _, c in pts])
    if x[-1] == x[0]:  # one point, or all at one count: a flat curve
        return float(y.mean())
    return float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2) / (x[-1] - x[0]))


def steps_to(points: Sequence[tuple[float, float]], threshold: float, censor: float) -> tuple[float, bool]:
    """``(agent-steps, censored)``: the first grid point whose completion reaches ``threshold``, or
    ``(censor, True)`` when none does."""
    for t, c in sorted(points):
        if c is not None and np.isfinite(c) and c >= threshold - 1e-12:
            return float(t), False
    return float(censor), True


def _per_1k(count: float, steps: float) -> float:
    return 1000.0 * count / steps if steps > 0 else math.nan


def endpoint_table(curve_seeds: Sequence[Mapping], robots: Sequence[Mapping], budget: int,
                   diagnostics: Sequence[Mapping] = ()) -> list[dict[str, Any]]:
    """One row per (method, setting, seed): the endpoints of the module docstring. ``curve_seeds``: the
    per-seed evaluation curve (``agent_steps``, ``completion``, ``contacts_robot``, ``robot_episodes``...);
    ``robots``: the raw robot rows (training rows give the online endpoints); ``diagnostics``: the runs'
    probe rows (``active_dynamic`` of the last evaluation)."""
    keys = ["method", *SETTING, "seed"]
    train = group_by([r for r in robots if r["phase"] == "train"], keys)
    dyn = {}
    for key, grp in group_by([d for d in diagnostics if d["phase"] == "eval"], keys).items():
        last = max(grp, key=lambda d: d["point"])
        dyn[key] = float(last.get("active_dynamic", 0.0) or 0.0)
    rows = []
    for key, grp in group_by(curve_seeds, keys).items():
        grp = sorted(grp, key=lambda r: r["point"])
        points = [(r["agent_steps"] or 0, r["completion"]) for r in grp]
        last = grp[-1]
        flat = len(grp) == 1  # a fixed policy: one evaluation
        tr = train.get(key, [])
        steps = sum(r["steps"] for r in tr)
        reach, censored = steps_to(points, THRESHOLD, 2 * budget) if not flat else (math.nan, False)
        n_robots = key[len(keys) - 2]
        rows.append({
            **dict(zip(keys, key)),
            "auc": last["completion"] if flat else auc_log(points),
            "final_completion": last["completion"],
            "steps_to_threshold": reach,
            "censored": censored,
            "online_completion": float(np.mean([r["success"] for r in tr])) if tr else math.nan,
            "online_robot_contacts": _per_1k(sum(r["contacts_robot"] for r in tr), steps) if tr else math.nan,
            "online_static_contacts": (_per_1k(sum(r["contacts_obstacle"] + r["contacts_wall"] for r in tr), steps)
                                       if tr else math.nan),
            "online_timeouts": float(np.mean([r["outcome"] == "timeout" for r in tr])) if tr else math.nan,
            "online_collisions": float(np.mean([r["outcome"] == "collision" for r in tr])) if tr else math.nan,
            "training_agent_steps": steps,
            "robot_contacts_per_episode": last["contacts_robot"] * n_robots,
            "dynamic_share": dyn.get(key, math.nan),
        })
    return rows
