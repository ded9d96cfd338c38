"""Compiled per-step bookkeeping of a batch of worlds (numba, cached on disk after the first call).

Rows are robots that act this step, in ascending slot order (slot ``s`` = robot ``s % n`` of world
``s // n``), so a world's rows are contiguous. Every kernel does what a few numpy calls would, in one
pass and with the same arithmetic, so that the per-step fixed cost stays small for one world and the
cost per robot stays flat for many.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class RuleParams(NamedTuple):
    """The constants of the period rules (:func:`rules`)."""

    n: int  # robots per world
    lifelong: bool  # an arrival gives a new goal instead of ending the period
    crash_ends: bool  # a crash ends the robot's period
    max_steps: int  # the episode's step limit
    codes: np.ndarray  # (3,) int8 outcome codes: goal, collision, timeout


class Tallies(NamedTuple):
    """The running counts the rules read and advance in place: per slot the period's steps, path length and
    nearest robot gap so far; per world the episode's step count."""

    steps: np.ndarray  # (S,) int64
    path_length: np.ndarray  # (S,)
    min_separation: np.ndarray  # (S,)
    num_steps: np.ndarray  # (E,) int64


class PeriodRows(NamedTuple):
    """What :func:`rules` writes per row: the flags, the outcome code and the ended period's totals."""

    terminated: np.ndarray  # (m,) bool
    truncated: np.ndarray  # (m,) bool
    outcome: np.ndarray  # (m,) int8
    period_end: np.ndarray  # (m,) bool
    period_steps: np.ndarray  # (m,) int64
    period_path: np.ndarray  # (m,)
    period_separation: np.ndarray  # (m,)


@njit(cache=True)
def turn(slots, actions, turns, headings, positions, before, turned):
    """``before`` = the rows' positions, ``turned`` = their headings turned by ``turns[actions]``, wrapped
    into ``[-pi, pi)`` (as ``(a + pi) % (2 pi) - pi``)."""
    two_pi = 2 * math.pi
    for o in range(slots.shape[0]):
        s = slots[o]
        before[o, 0], before[o, 1] = positions[s, 0], positions[s, 1]
        turned[o] = (headings[s] + turns[actions[o]] + math.pi) % two_pi - math.pi


@njit(cache=True)
def world_bounds(slots, n, num_worlds):
    """(num_worlds + 1,) offsets: world ``w``'s rows are ``bounds[w]:bounds[w + 1]``."""
    bounds = np.zeros(num_worlds + 1, np.int64)
    for o in range(slots.shape[0]):
        bounds[slots[o] // n + 1] += 1
    for w in range(num_worlds):
        bounds[w + 1] += bounds[w]
    return bounds


@njit(cache=True)
def clear_worlds(slots, n, clearance, nb_dist, two_radius, step, clear):
    """``clear[w]``: every row of world ``w`` has more than a step of clearance and its nearest robot gap
    exceeds two steps (no neighbour slots: never clear), so its next step provably touches nothing."""
    k = nb_dist.shape[1]
    w_prev = -1
    for o in range(slots.shape[0]):
        w = slots[o] // n
        ok = k > 0 and clearance[o] > step + 0.5 and nb_dist[o, 0] - two_radius > 2 * step + 0.5
        if w != w_prev:
            clear[w] = ok
            w_prev = w
        else:
            clear[w] = clear[w] and ok


@njit(cache=True)
def rules(slots, arrived, hit_static, hit_robot, gaps, params, tallies, out):
    """The period rules of one step (``params`` a :class:`RuleParams`, ``tallies`` the :class:`Tallies`
    advanced in place, ``out`` the :class:`PeriodRows` written); returns how many rows have an outcome.

    Advances each stepping world's step count, folds the nearest robot gap into the running minimum,
    and per row sets terminated (goal unless lifelong; a crash when ``crash_ends``), truncated (step
    limit), the outcome code (``codes`` = goal, collision, timeout; 0 none) and, where the period ended
    (terminated, truncated or a lifelong arrival), that period's steps, path length and separation.
    """
    n, lifelong, crash_ends, max_steps, codes = params
    steps, path_length, min_separation, num_steps = tallies
    terminated, truncated, outcome, period_end, period_steps, period_path, period_separation = out
    m = slots.shape[0]
    w_prev = -1
    for o in range(m):
        w = slots[o] // n
        if w != w_prev:
            num_steps[w] += 1
            w_prev = w
    ends = 0
    for o in range(m):
        s = slots[o]
        if gaps.shape[1] > 0:
            min_separation[s] = min(min_separation[s], gaps[o, 0])
        crashed = hit_static[o] or hit_robot[o]
        t = (arrived[o] and not lifelong) or (crashed and crash_ends)
        tr = (not t) and num_steps[s // n] >= max_steps
        terminated[o], truncated[o] = t, tr
        outcome[o] = codes[0] if arrived[o] else codes[1] if crashed else codes[2] if tr else 0
        if outcome[o] != 0:
            ends += 1
        period_end[o] = t or tr or (arrived[o] and lifelong)
        if period_end[o]:
            period_steps[o], period_path[o], period_separation[o] = steps[s], path_length[s], min_separation[s]
        else:
            period_steps[o], period_path[o], period_separation[o] = 0, 0.0, np.inf
    return ends


@njit(cache=True)
def weighted_sum(terms, weights, out):
    """``out[o] = terms[o, 0] * weights[0] + terms[o, 1] * weights[1] + ...``, added left to right."""
    for o in range(terms.shape[0]):
        acc = terms[o, 0] * weights[0]
        for j in range(1, terms.shape[1]):
            acc += terms[o, j] * weights[j]
        out[o] = acc
