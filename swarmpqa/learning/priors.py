"""PQA: predict a direction, rank the actions by it, turn the ranks into selection weights.

The paper's PQA (section II.B) sums vectors pointing away from the obstacles the front sensors see
(``F = |F| angle alpha``, eq. 3; ``alpha`` lies in [90, 270] degrees because the obstacles are in front)
and distinguishes four cases:

1. nothing in view (``F = 0``, the paper's ``alpha = 0``): go straight;
2. ``165 <= alpha <= 195`` (repulsion straight back, obstacle dead ahead): turn around (-180);
3. ``90 <= alpha < 165`` (obstacle to the front right): rank the actions, left turns first;
4. ``195 < alpha <= 270`` (obstacle to the front left): rank the actions, right turns first.

Our general rule (``/work/shared/DESIGN.md``): the *predicted direction* ``beta`` is the bisector of
"keep going" and "flee" -- the direction of ``heading + F/|F|``, i.e. ``beta = alpha / 2`` with alpha
wrapped to (-180, 180] -- and the actions are ranked by the angular distance between their turn angle
and ``beta`` (ties to the lower action index). For ``alpha`` in [90, 165) that gives
``+40, +20, 0, -20, -40, -180``; in (195, 270] ``-40, -20, 0, +20, +40, -180`` (the paper's cases 3 and
4); cases 1 and 2 select the forced action. A rank ``r`` (0 = best) becomes the prior weight
``rank_decay ** r``, i.e. the logit ``r * ln(rank_decay)``, which PQA adds to the ``Q * ln k`` logits of
eq. 4; a forced action gets logit 0 and every other ``FORCED_PENALTY`` (finite, so ``min_prob`` keeps
every probability non-zero and a greedy evaluation can still let learned Q values decide).

The same machinery gives the priors *beyond the paper*: the dynamic prior uses the repulsion from the
*predicted* positions of the nearby robots (cases 1-4 the same way), the goal prior ranks the actions by
their angular distance to the goal bearing itself (no bisector, no forced case).

:class:`PriorTable` precomputes the rank logits on a 0.1-degree grid of ``alpha`` so that the learner's
hot path is a table lookup; the functions :func:`pqa_ranking` and :func:`pqa_logits` are exact.
"""

from __future__ import annotations

import math

import numpy as np

FORCED_PENALTY = -50.0
_TWO_PI = 2 * math.pi


def wrap(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped into ``[-pi, pi)``."""
    return (np.asarray(angle, dtype=float) + math.pi) % _TWO_PI - math.pi


def straight_action(turn_angles: np.ndarray) -> int:
    """Index of the action with the smallest turn (0 degrees in the paper's table)."""
    return int(np.argmin(np.abs(wrap(turn_angles))))


def turnaround_action(turn_angles: np.ndarray) -> int:
    """Index of the action closest to a half turn (-180 degrees in the paper's table)."""
    return int(np.argmax(np.abs(wrap(turn_angles))))


def predicted_direction(alpha: np.ndarray | float) -> np.ndarray:
    """The bisector of straight ahead and the repulsion direction ``alpha`` (radians): ``alpha / 2``."""
    a = -wrap(-np.asarray(alpha, dtype=float))  # (-pi, pi]: a repulsion straight back stays at +pi
    return a / 2


def rank_by_direction(turn_angles: np.ndarray, direction: np.ndarray | float) -> np.ndarray:
    """Rank (0 = closest) of every action by the angular distance of its turn to ``direction``.

    ``direction`` has any shape ``S``; the result has shape ``S + (n_actions,)``.
    """
    turns = np.asarray(turn_angles, dtype=float)
    d = np.abs(wrap(turns - np.asarray(direction, dtype=float)[..., None]))
    d = np.round(d, 12)  # equal distances (e.g. +-20 degrees from straight) tie exactly
    order = np.argsort(d, axis=-1, kind="stable")
    return np.argsort(order, axis=-1, kind="stable")


def pqa_case(alpha: float, clear: bool = False, turnaround_deg: float = 15.0) -> int:
    """The paper's case (1-4) for a repulsion direction ``alpha`` (radians, + = left)."""
    if clear:
        return 1
    deg = math.degrees(float(alpha)) % 360.0
    if abs(deg - 180.0) <= turnaround_deg + 1e-9:
        return 2
    return 3 if deg < 180.0 else 4


def pqa_ranking(alpha: float, turn_angles: np.ndarray, clear: bool = False,
                turnaround_deg: float = 15.0) -> list[int]:
    """Action indices, best first, that PQA prefers for repulsion direction ``alpha`` (radians).

    Cases 1 and 2 put the forced action (straight / turn around) first and rank the rest by the
    predicted direction; cases 3 and 4 are the rank by the predicted direction itself.
    """
    turns = np.asarray(turn_angles, dtype=float)
    case = pqa_case(alpha, clear, turnaround_deg)
    beta = 0.0 if case == 1 else float(predicted_direction(alpha))
    order = list(np.argsort(rank_by_direction(turns, beta), kind="stable"))
    forced = {1: straight_action(turns), 2: turnaround_action(turns)}.get(case)
    if forced is not None:
        order.remove(forced)
        order.insert(0, forced)
    return [int(i) for i in order]


def _rank_logits(ranks: np.ndarray, rank_decay: float) -> np.ndarray:
    return ranks * math.log(rank_decay)


def pqa_logits(alpha: np.ndarray, clear: np.ndarray, turn_angles: np.ndarray, rank_decay: float,
               turnaround_deg: float = 15.0) -> np.ndarray:
    """Exact PQA prior logits ``(n, A)`` for repulsion directions ``alpha`` ``(n,)`` (radians)."""
    turns = np.asarray(turn_angles, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    clear = np.asarray(clear, dtype=bool)
    logits = _rank_logits(rank_by_direction(turns, predicted_direction(alpha)), rank_decay)
    back = np.abs(np.abs(wrap(alpha)) - math.pi) <= math.radians(turnaround_deg) + 1e-12
    a = len(turns)
    straight = np.full(a, FORCED_PENALTY)
    straight[straight_action(turns)] = 0.0
    around = np.full(a, FORCED_PENALTY)
    around[turnaround_action(turns)] = 0.0
    logits = np.where(back[..., None], around, logits)
    return np.where(clear[..., None], straight, logits)


def goal_logits(bearing: np.ndarray, turn_angles: np.ndarray, rank_decay: float) -> np.ndarray:
    """Goal prior logits ``(n, A)``: actions ranked by angular distance to the goal ``bearing``."""
    return _rank_logits(rank_by_direction(turn_angles, bearing), rank_decay)


class PriorTable:
    """Rank logits of a prior, tabulated over the direction angle on a ``resolution``-degree grid.

    ``kind`` is ``"pqa"`` (repulsion direction: bisector rank plus the forced cases, the last row being
    the "nothing in view" case) or ``"goal"`` (attraction: rank by the angle itself).
    """

    def __init__(self, kind: str, turn_angles: np.ndarray, rank_decay: float, turnaround_deg: float = 15.0,
                 resolution: float = 0.1) -> None:
        if kind not in ("pqa", "goal"):
            raise ValueError(f"prior kind must be 'pqa' or 'goal', got {kind!r}")
        self.kind = kind
        self.n_bins = int(round(360.0 / resolution))
        self._scale = self.n_bins / _TWO_PI
        centres = (np.arange(self.n_bins) + 0.5) / self._scale
        turns = np.asarray(turn_angles, dtype=float)
        if kind == "pqa":
            rows = pqa_logits(centres, np.zeros(self.n_bins, bool), turns, rank_decay, turnaround_deg)
            clear = pqa_logits(np.zeros(1), np.ones(1, bool), turns, rank_decay, turnaround_deg)
            rows = np.vstack([rows, clear])
        else:
            rows = goal_logits(centres, turns, rank_decay)
        self.rows = rows  # (n_bins [+1], A)

    def index(self, angle: np.ndarray, clear: np.ndarray | None = None) -> np.ndarray:
        """Row index of each angle (radians); ``clear`` rows point at the "nothing in view" row."""
        idx = (np.floor((np.asarray(angle) % _TWO_PI) * self._scale)).astype(np.int64)
        np.minimum(idx, self.n_bins - 1, out=idx)
        if clear is not None:
            idx[clear] = self.n_bins
        return idx

    def __call__(self, angle: np.ndarray, clear: np.ndarray | None = None) -> np.ndarray:
        """Prior logits ``(n, A)`` of each angle."""
        return self.rows[self.index(angle, clear)]
