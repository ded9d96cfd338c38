"""PQA: predict a direction, rank the actions by it, turn the ranks into selection weights.

The paper's PQA (section II.B) sums vectors pointing away from the obstacles the front sensors see
(``F = |F| angle alpha``, eq. 3; ``alpha`` lies in [90, 270] degrees because the obstacles are in front)
and distinguishes four cases:

1. nothing in view (``F = 0``, the paper's ``alpha = 0``): go straight;
2. ``165 <= alpha <= 195`` (repulsion straight back, obstacle dead ahead): turn around (-180);
3. ``90 <= alpha < 165`` (obstacle to the front right): one fixed list, left turns first:
   ``+40, +20, 0, -20, -40, -180``;
4. ``195 < alpha <= 270`` (obstacle to the front left): the mirror, ``-40, -20, 0, +20, +40, -180``.

Two *rank rules* (``LayeredQConfig.rank_rule``):

* ``paper`` -- exactly the above: cases 3 and 4 each give one fixed list, whatever ``alpha`` is inside
  the case. For another action set the list is "every forward action ordered from the most left
  (case 3) or the most right (case 4) turn, the reversing actions last".
* ``bisector`` -- our generalisation: the *predicted direction* ``beta`` is the bisector of "keep going"
  and "flee" (the direction of ``heading + F/|F|``, i.e. ``beta = alpha / 2`` with alpha wrapped to
  (-180, 180]), and the actions are ranked by the angular distance between their turn and ``beta``
  (ties to the lower action index). Away from the case edges this gives the paper's lists; near them
  the list changes inside a case (-180 moves up to 4th place). Cases 1 and 2 are the same in both.

A rank ``r`` (0 = best) becomes the prior weight ``rank_decay ** r``, i.e. the logit
``r * ln(rank_decay)``, which PQA adds to the ``Q * ln k`` logits of eq. 4; a forced action (cases 1 and
2) gets logit 0 and every other ``FORCED_PENALTY`` (finite, so ``min_prob`` keeps every probability
non-zero).

The same machinery gives the priors *beyond the paper*: the dynamic prior uses the repulsion from the
*predicted* positions of the nearby robots (cases 1-4 the same way, on any side), the goal prior ranks the
actions by their angular distance to the goal bearing itself (no forced case).

:class:`PriorTable` tabulates the rank logits exactly, one row per interval of ``alpha`` on which the
ranking is constant, so that the learner's hot path is a table lookup.
"""

from __future__ import annotations

import math

import numpy as np

FORCED_PENALTY = -50.0
RANK_RULES = ("paper", "bisector")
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


def side_ranks(turn_angles: np.ndarray, left_first: bool) -> np.ndarray:
    """The paper's fixed lists as ranks ``(n_actions,)``: forward actions from the most left turn (or the
    most right one), then the reversing actions (|turn| > 90 degrees), each group in a stable order."""
    turns = wrap(np.asarray(turn_angles, dtype=float))
    back = np.abs(turns) > math.pi / 2 + 1e-12
    key = np.where(back, np.inf, -turns if left_first else turns)
    order = np.argsort(key, kind="stable")
    return np.argsort(order, kind="stable")


def case_ranks(alpha: np.ndarray, turn_angles: np.ndarray, rule: str) -> np.ndarray:
    """Ranks ``S + (n_actions,)`` of cases 3 and 4 for repulsion directions ``alpha`` of shape ``S``."""
    alpha = np.asarray(alpha, dtype=float)
    if rule == "bisector":
        return rank_by_direction(turn_angles, predicted_direction(alpha))
    if rule != "paper":
        raise ValueError(f"rank rule must be one of {RANK_RULES}, got {rule!r}")
    left = wrap(alpha) >= 0  # repulsion to the left half (0 <= alpha < 180 degrees): case 3
    return np.where(left[..., None], side_ranks(turn_angles, True), side_ranks(turn_angles, False))


def pqa_ranking(alpha: float, turn_angles: np.ndarray, clear: bool = False, turnaround_deg: float = 15.0,
                rule: str = "paper") -> list[int]:
    """Action indices, best first, that PQA prefers for repulsion direction ``alpha`` (radians).

    Cases 1 and 2 put the forced action (straight / turn around) first and rank the rest by the case's
    list; cases 3 and 4 are the rule's list itself.
    """
    turns = np.asarray(turn_angles, dtype=float)
    case = pqa_case(alpha, clear, turnaround_deg)
    order = list(np.argsort(case_ranks(0.0 if case == 1 else float(alpha), turns, rule), kind="stable"))
    forced = {1: straight_action(turns), 2: turnaround_action(turns)}.get(case)
    if forced is not None:
        order.remove(forced)
        order.insert(0, forced)
    return [int(i) for i in order]


def _rank_logits(ranks: np.ndarray, rank_decay: float) -> np.ndarray:
    return ranks * math.log(rank_decay)


def pqa_logits(alpha: np.ndarray, clear: np.ndarray, turn_angles: np.ndarray, rank_decay: float,
               turnaround_deg: float = 15.0, rule: str = "paper") -> np.ndarray:
    """Exact PQA prior logits ``(n, A)`` for repulsion directions ``alpha`` ``(n,)`` (radians)."""
    turns = np.asarray(turn_angles, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    clear = np.asarray(clear, dtype=bool)
    logits = _rank_logits(case_ranks(alpha, turns, rule), rank_decay)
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
    """Rank logits of a prior, exact and tabulated over the direction angle.

    The ranking is piecewise constant in the direction ``alpha``: it changes only where two actions are
    equally far from the predicted direction (bisector rule), at 180 degrees (paper rule) and (``"pqa"``)
    at the edges of the turn-around window. The
    table has one row per interval between those breakpoints (``breakpoints``, in turns of ``alpha``), so
    the row of an angle is the number of breakpoints ``<=`` it -- a sum of threshold tests, which is how
    :class:`~swarmpqa.learning.discretize.StateEncoder` computes it for the whole swarm. ``kind`` is
    ``"pqa"`` (repulsion direction: the ``rule``'s lists plus the forced cases; row ``clear_row`` is the
    "nothing in view" case) or ``"goal"`` (attraction: rank by the angle itself).
    """

    def __init__(self, kind: str, turn_angles: np.ndarray, rank_decay: float,
                 turnaround_deg: float = 15.0, rule: str = "paper") -> None:
        if kind not in ("pqa", "goal"):
            raise ValueError(f"prior kind must be 'pqa' or 'goal', got {kind!r}")
        if rule not in RANK_RULES:
            raise ValueError(f"rank rule must be one of {RANK_RULES}, got {rule!r}")
        self.kind, self.rule = kind, rule
        turns = np.asarray(turn_angles, dtype=float)
        mids = (turns[:, None] + turns[None, :]) / 2  # equal distance from two actions (pairs a < b)
        iu = np.triu_indices(len(turns), 1)
        beta = np.concatenate([mids[iu], mids[iu] + math.pi])
        if kind == "pqa":
            w = math.radians(turnaround_deg)
            # the lists change where two actions are equally far from beta = alpha / 2 (bisector rule) or
            # where alpha crosses 180 degrees (paper rule); the window [pi - w, pi + w] is closed, so its
            # upper edge moves up one ulp
            turns_of_rule = 2 * beta if rule == "bisector" else np.zeros(0)
            edges = np.concatenate([turns_of_rule, [math.pi - w, math.pi]]) / _TWO_PI % 1.0
            edges = np.append(edges, np.nextafter((math.pi + w) / _TWO_PI, 1.0))
        else:
            edges = beta / _TWO_PI % 1.0
        edges = np.unique(np.round(edges, 12))
        self.breakpoints = edges[edges > 0]  # (K,) turns; interval i = [bp_{i-1}, bp_i)
        lo = np.concatenate([[0.0], self.breakpoints])
        hi = np.concatenate([self.breakpoints, [1.0]])
        centres = (lo + hi) / 2 * _TWO_PI
        if kind == "pqa":
            rows = pqa_logits(centres, np.zeros(len(centres), bool), turns, rank_decay, turnaround_deg, rule)
            clear = pqa_logits(np.zeros(1), np.ones(1, bool), turns, rank_decay, turnaround_deg, rule)
            self.rows = np.vstack([rows, clear])  # (K + 2, A)
            self.clear_row = len(centres)
        else:
            self.rows = goal_logits(centres, turns, rank_decay)  # (K + 1, A)
            self.clear_row = None

    def index(self, angle: np.ndarray, clear: np.ndarray | None = None) -> np.ndarray:
        """Row index of each angle (radians); ``clear`` rows point at the "nothing in view" row."""
        turn = (np.asarray(angle, dtype=float) / _TWO_PI) % 1.0
        idx = np.searchsorted(self.breakpoints, turn, side="right").astype(np.int64)
        if clear is not None:
            if self.clear_row is None:
                raise ValueError("a goal prior has no 'nothing in view' row")
            idx = np.where(clear, self.clear_row, idx)
        return idx

    def __call__(self, angle: np.ndarray, clear: np.ndarray | None = None) -> np.ndarray:
        """Prior logits ``(n, A)`` of each angle."""
        return self.rows[self.index(angle, clear)]
