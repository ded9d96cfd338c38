"""The paper reproduction's metrics vocabulary.

Metrics, per (strategy, density) and *unit* (a seed: one world with its start points pooled; or a task:
one start point of one world, the finer unit used as a second view):

* ``completion_pct`` -- percent of training periods that reached the goal (Fig. 6);
* ``steps_completed`` -- mean steps of the periods that reached the goal (Fig. 5, the literal reading;
  conditional on completing);
* ``completion_final_pct``, ``steps_completed_final`` -- the same two, over the periods of the
  curriculum's hold phase only (every start at the final distance): the comparison at equal task length,
  free of the bias that a strategy completing mostly the early, short periods has short completions;
* ``steps_per_completion`` -- all training steps / completed periods (the learning cost of one success;
  unconditional: the steps of failed periods count);
* ``steps_both_completed`` (paired tests only) -- the steps of two strategies over only the training
  periods both completed: the same period of a start point has the same map, goal and start for every
  strategy, so this compares equally long tasks like with like;
* ``first_completion_steps`` (per-unit tables only) -- training steps spent before the first completion
  (censored at the total when a task never completed; the count of such tasks is reported);
* ``eval_success`` -- share of the held-out greedy periods of the last evaluation that reached the goal;
* ``periods_to_target`` -- the learning speed of :mod:`experiments.learning_speed`: training periods until
  the seed's greedy success rate (its start points pooled) first reaches 80 % of the best strategy's
  plateau (seed unit only).

The greedy evaluation curve (:data:`CURVE`), per seed and evaluation point over the held-out periods of
its start points: ``success`` (share that reached the goal), ``steps_completed`` (mean steps of those),
``timeout`` and ``collision`` (shares ending at the step limit / in a collision).
"""

from __future__ import annotations

SPEC_COLUMNS = ("strategy", "sensor_layout", "training", "phase_two", "learner", "density", "seed", "start_point")
# name: (label, the direction the paper claims is better)
METRICS = {
    "completion_pct": ("completion % of training periods", "higher"),
    "steps_completed": ("mean steps of completed periods (conditional: completed periods only)", "lower"),
    "completion_final_pct": ("completion % at the final distance", "higher"),
    "steps_completed_final": ("mean steps of completed periods at the final distance (conditional)", "lower"),
    "steps_per_completion": ("training steps per completed period (all steps / completions)", "lower"),
    "eval_success": ("greedy success after training (share of held-out periods)", "higher"),
    "periods_to_target": ("training periods to 80 % of the best plateau (greedy success)", "lower"),
}
# metrics of a pair of strategies, computed in the paired tests only
PAIRED = {"steps_both_completed": ("mean steps over the training periods both strategies completed", "lower")}
LABELS = {**METRICS, **PAIRED}
CURVE = ("success", "steps_completed", "timeout", "collision")
SHARES = ("eval_success", "success", "timeout", "collision")  # shares in [0, 1]; *_pct metrics in [0, 100]


def bounds(metric: str) -> tuple[float, float]:
    """The range of a metric's value and interval: [0, 100] for percentages, [0, 1] for shares, else >= 0."""
    if metric.endswith("_pct"):
        return 0.0, 100.0
    return (0.0, 1.0) if metric in SHARES else (0.0, float("inf"))
# the strategy pairs compared, in this order; every other arm (``pqa+online``, ``pqa[sensor_layout=front]``)
# is compared with its strategy's default arm, and PQA with RA within each arm both strategies ran
PAIRS = (("pqa", "ra"), ("boltzmann", "ra"), ("pqa", "boltzmann"))


def arm_of(row) -> str:
    """The ``strategy`` column of the tables: the strategy and how its arm differs from the default."""
    from experiments.paper.spec import arm_name

    return arm_name(row["strategy"], row["sensor_layout"], row["training"], row["phase_two"], row["learner"])
