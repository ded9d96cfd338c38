"""The crowd study's metrics vocabulary: the names, labels and good directions of every reported metric,
the columns that identify a run and a setting, and the names of settings in prose and figures.

Final metrics come from the greedy evaluation episodes, reduced to one number per seed (the unit of the
intervals and the paired tests, since every method meets the same maps and tasks):
``completion`` (robots reaching their goal), ``steps_to_goal`` (mean steps of the robots that arrived:
*conditional* on arriving, so a method that arrives only on easy tasks looks fast), ``steps_charged`` (its
unconditional complement: every robot's steps, the step limit charged to each robot that did not arrive),
``contacts_obstacle``/``contacts_wall``/``contacts_robot`` (per robot and
episode), ``timeout_rate``, ``collision_rate``, ``path_efficiency`` (A* shortest path on the map / path flown, arrivals
only), ``min_separation`` (closest rim-to-rim gap to another robot, robots that met one), ``met_rate``
(robot-episodes in which another robot came within neighbour-sensing range), ``team_success`` (all robots
of an episode arrived) and ``makespan`` (steps until the last robot arrived, episodes with team success);
beside them ``train_completion``, the completion rate over all training periods (selection strategy and
learning on), and ``periods_to_target``, the learning speed of :mod:`experiments.learning_speed` (training
periods until the seed's greedy completion first reaches 80 % of the best method's plateau). The same
per-seed reduction, at every evaluation point, gives the greedy evaluation curve (:data:`CURVE`).
The paired tests add ``steps_both_arrived`` (:data:`PAIRED`): the steps of two methods over only the
robot-tasks both arrived on, the like-with-like comparison of their speed.

*Privileged* baselines (:data:`PRIVILEGED`) read more than the observation the learners get; every table
and figure marks them (:func:`shown`), and they are reference points, not peers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from experiments import variants
from experiments.crowd.spec import method_name, trained_policies, unmasked

SPEC_COLUMNS = ("policy", "strategy", "checkpoint", "training", "phase_two", "learner", "mask", "scenario",
                "density", "n_agents", "seed")
SETTING = ("scenario", "density", "n_agents")
# name: (label, the better direction or None where neither is better)
METRICS: dict[str, tuple[str, str | None]] = {
    "completion": ("completion rate", "higher"),
    "steps_to_goal": ("steps to goal (conditional: arrived robots only)", "lower"),
    "steps_charged": ("steps, non-arrivals charged the step limit", "lower"),
    "contacts_obstacle": ("obstacle contacts / robot", "lower"),
    "contacts_wall": ("wall contacts / robot", "lower"),
    "contacts_robot": ("robot contacts / robot", "lower"),
    "timeout_rate": ("timeout rate", "lower"),
    "collision_rate": ("collision rate", "lower"),
    "path_efficiency": ("path efficiency (conditional: arrived robots)", "higher"),
    "min_separation": ("min separation (conditional: robots that met one)", "higher"),
    "met_rate": ("met another robot (share of robot-episodes)", None),
    "team_success": ("team success", "higher"),
    "makespan": ("makespan (conditional: team successes)", "lower"),
    "train_completion": ("completion rate during training", "higher"),
    "periods_to_target": ("training periods to 80 % of the best plateau (greedy completion)", "lower"),
}
# metrics defined on a subset of the robots or episodes, so a mean of them is conditional on that subset
CONDITIONAL = ("steps_to_goal", "path_efficiency", "min_separation", "makespan")
# metrics of a pair of methods, computed in the paired tests only
PAIRED: dict[str, tuple[str, str | None]] = {
    "steps_both_arrived": ("steps to goal on the robot-tasks both methods arrived on", "lower"),
}
LABELS = {**METRICS, **PAIRED}
# policies that read more than the observation: {name: what they read}
PRIVILEGED = {"orca": "reads the true positions, velocities and goals of every robot, the obstacle polygons "
                      "and the free-space grid, not the observation"}
# metrics of the greedy evaluation curve (one value per seed and evaluation point)
CURVE = ("completion", "steps_to_goal", "steps_charged", "timeout_rate", "collision_rate", "contacts_robot",
         "contacts_obstacle", "met_rate", "team_success")
# metrics with a paired test between methods
TESTED = ("periods_to_target", "train_completion", "completion", "steps_to_goal", "steps_charged", "contacts_robot",
          "contacts_obstacle", "team_success", "path_efficiency")
# PQA against RA, in this order, in the summary
HEADLINE = ("periods_to_target", "train_completion", "completion", "steps_to_goal", "steps_charged",
            "steps_both_arrived", "contacts_robot", "contacts_obstacle", "team_success")
PQA, RA = "layered:pqa", "layered:ra"
RATES = ("completion", "timeout_rate", "collision_rate", "met_rate", "team_success", "train_completion")


def bounds(metric: str) -> tuple[float, float]:
    """The range a metric's value (and so its interval) can take: [0, 1] for rates, [0, inf) otherwise."""
    return (0.0, 1.0) if metric in RATES else (0.0, float("inf"))


def method_of(row: Mapping[str, Any]) -> str:
    """``"layered:pqa"`` for a row of the learner with a strategy (``"layered:pqa+two_phase"`` for a
    variant), ``"mappo:NAME"`` for a saved policy, else the policy name; ``"+shield"`` behind a mask."""
    variant = variants.suffix(row.get("training") or variants.ONLINE, row.get("phase_two") or variants.FINE_TUNE,
                              row.get("learner") or "")
    return method_name(row["policy"], row["strategy"], row.get("checkpoint") or "", variant, row.get("mask") or "")


def base_method(method: str) -> str:
    """``layered:pqa`` for a learner variant such as ``layered:pqa+two_phase`` or ``layered:pqa[shield=False]``;
    any other method is its own base."""
    cut = [i for i in (method.find("+"), method.find("[")) if i > 0]
    return method[: min(cut)] if cut else method


def is_privileged(method: str) -> bool:
    """A method of a :data:`PRIVILEGED` policy."""
    return unmasked(method).split(":")[0] in PRIVILEGED


def shown(method: str) -> str:
    """The method's name in tables and figures: ``"orca (privileged)"`` for a privileged baseline."""
    return f"{method} (privileged)" if is_privileged(method) else method


def trains_on_steps(method: str) -> bool:
    """A method trained in agent-steps in the run (its evaluation points are agent-steps, not periods)."""
    return unmasked(method) in trained_policies()


def setting_of(row: Mapping[str, Any]) -> tuple:
    """The (scenario, density, agent count) of a row."""
    return tuple(row[k] for k in SETTING)


def robots(n: int) -> str:
    """``"1 robot"``, ``"8 robots"``."""
    return f"{n} robot{'' if n == 1 else 's'}"


def panel_name(setting: Sequence[Any]) -> str:
    """``"random, 10 % obstacles, 8 robots"`` for a (scenario, density, agent count) setting."""
    scen, d, n = setting
    return f"{scen}, {100 * d:g} % obstacles, {robots(n)}"
