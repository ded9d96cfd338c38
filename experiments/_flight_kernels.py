"""The flights engine's per-step book-keeping as compiled calls: the step's rows (:func:`rows_of`), the
episodes' tallies (:func:`book`), the lanes that finished (:func:`finished_lanes`), and the rows a learner
batch's next contexts and update read (:func:`gather`) and its next selection keeps (:func:`kept_rows`,
:func:`merged`).

Every batched step of :func:`experiments.flights.fly` adds the step to each lane's episode under way --
steps, returns, contacts, each robot's outcome and the step it finished at -- and to the probes'
counters (robot-steps by driving behaviour, behaviour switches, who drove at a period's end). Written as
numpy operations that is some thirty small array calls a step, each costing more than its arithmetic;
here it is one loop over the step's rows (and the same for the gathers and masks around the learners'
calls). ``tests/test_experiments_flight_kernels.py`` checks each kernel against its numpy formulation
number for number.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from swarmpqa.codes import OUTCOME_COLLISION, OUTCOME_TIMEOUT


class Rows(NamedTuple):
    """The step's rows: robot ``robot[i]`` of lane ``lane[i]`` acted, driven by ``behaviour[i]``; the row
    belongs to a training flight where ``learning[i]``."""

    lane: np.ndarray  # (m,) int64
    robot: np.ndarray  # (m,) int64
    behaviour: np.ndarray  # (m,) int64
    learning: np.ndarray  # (m,) bool


class Outcome(NamedTuple):
    """What the batched env returned for the step, ``(L, n, ...)`` per lane and robot."""

    rewards: np.ndarray  # (L, n) float, 0 where the robot did not act
    terminated: np.ndarray  # (L, n) bool
    truncated: np.ndarray  # (L, n) bool
    outcome: np.ndarray  # (L, n) int: 0 none, else 1 + OUTCOMES index
    contacts: np.ndarray  # (L, n, 3) int: this step's contacts by partner kind


class Tallies(NamedTuple):
    """The engine's running counts, updated in place."""

    steps: np.ndarray  # (L,) int64 steps of each lane's episode
    returns: np.ndarray  # (L, n) float
    contacts: np.ndarray  # (L, n, 3) int64
    outcome: np.ndarray  # (L, n) int64 the robot's outcome code at its period's end
    done_at: np.ndarray  # (L, n) int64 the episode step it ended at
    counts: np.ndarray  # (L, B) int64 robot-steps by driving behaviour
    switches: np.ndarray  # (L,) int64 steps whose behaviour differs from the robot's previous one
    ended: np.ndarray  # (L, O, B) int64 (outcome, behaviour) of counted outcomes
    last: np.ndarray  # (L, n) int64 each robot's previous behaviour, -1 for none


@njit(cache=True)
def book(rows, step, tallies):
    """Add one step to ``tallies`` (a :class:`Tallies`) from ``rows`` (:class:`Rows`) and ``step``
    (:class:`Outcome`); returns ``(L,)`` bool, the lanes that stepped. A training row counts every outcome
    its step reports, an evaluation row its robot's final one (the step limit or a crash where the env
    reports none); a robot whose period ended has no previous behaviour."""
    lane, robot, behaviour, learning = rows
    rewards, terminated, truncated, outcome_, contacts_ = step  # the trailing _: the step's, not the tallies'
    steps, returns, contacts, outcome, done_at, counts, switches, ended, last = tallies
    n_lanes, n = rewards.shape
    stepped = np.zeros(n_lanes, np.bool_)
    for i in range(lane.shape[0]):
        stepped[lane[i]] = True
    for k in range(n_lanes):
        if stepped[k]:
            steps[k] += 1
        for r in range(n):
            returns[k, r] += rewards[k, r]
            for c in range(contacts.shape[2]):
                contacts[k, r, c] += contacts_[k, r, c]
    for i in range(lane.shape[0]):
        k, r, b = lane[i], robot[i], behaviour[i]
        code = np.int64(outcome_[k, r])
        done = terminated[k, r] or truncated[k, r]
        final = code if code > 0 else (OUTCOME_TIMEOUT if truncated[k, r] else OUTCOME_COLLISION)
        if done:
            outcome[k, r] = final
            done_at[k, r] = steps[k]
        counts[k, b] += 1
        prev = last[k, r]
        if prev >= 0 and prev != b:
            switches[k] += 1
        last[k, r] = -1 if done else b
        if learning[i]:
            if code > 0:
                ended[k, code - 1, b] += 1
        elif done:
            ended[k, final - 1, b] += 1
    return stepped


@njit(cache=True)
def rows_of(in_space, group):
    """The step's rows: every robot in its world (``in_space`` ``(L, n)``) of every lane in flight
    (``group[k] >= 0``, the lane's learner group), ordered by group, then lane, then robot -- the order of
    a stable sort by group of the rows in lane-major order. Returns ``(lane, robot, key, per_lane, alone,
    bounds, learning)``: each row's lane, robot and group, each lane's row count, the rows that are their
    lane's only one, the row bounds ``[0, ..., m]`` of the groups, and the rows of training flights (an even
    group: ``2 * batch + 0``)."""
    n_lanes, n = in_space.shape
    per_lane = np.zeros(n_lanes, np.int64)
    m = 0
    top = -1
    for k in range(n_lanes):
        if group[k] >= 0:
            for r in range(n):
                if in_space[k, r]:
                    per_lane[k] += 1
            m += per_lane[k]
            top = max(top, group[k])
    lane, robot, key = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m, np.int64)
    alone, learning = np.empty(m, np.bool_), np.empty(m, np.bool_)
    cuts = [0]
    o = 0
    for g in range(top + 1):
        start = o
        for k in range(n_lanes):
            if group[k] != g:
                continue
            for r in range(n):
                if in_space[k, r]:
                    lane[o], robot[o], key[o], alone[o], learning[o] = k, r, g, per_lane[k] == 1, g % 2 == 0
                    o += 1
        if o > start:
            cuts.append(o)
    return lane, robot, key, per_lane, alone, np.array(cuts, np.int64), learning


@njit(cache=True)
def finished_lanes(per_lane, in_space):
    """The lanes that had rows this step (``per_lane > 0``) and have no robot left in their world."""
    out = []
    for k in range(per_lane.shape[0]):
        if per_lane[k] > 0:
            left = False
            for r in range(in_space.shape[1]):
                left = left or in_space[k, r]
            if not left:
                out.append(k)
    return out


@njit(cache=True)
def gather(lane, robot, learning, alone, in_space, obs, terminated, truncated, reward_terms, cols):
    """The step's outputs at the rows ``(lane[i], robot[i])`` of one learner batch, as its next context call
    and its update read them: the observations ``(m, D)``, ``terminated`` ``(m,)``, ``terminated or
    truncated`` ``(m,)`` (the period ended), the reward terms ``(m, len(cols))`` (columns ``cols`` of the env's
    ``(L, n, T)`` terms in that order) -- what ``obs[lane, robot]``, ``terminated[lane, robot]``, ... give, in
    one call -- and each row's one-row flag for the context: a training row's (``learning``) is this step's
    ``alone`` (its update's next context is formed over this step's rows), an evaluation row's whether its lane
    has one robot left in its world (``in_space`` ``(L, n)`` after the step), as the next step's rows have."""
    m = lane.shape[0]
    x = np.empty((m, obs.shape[2]), obs.dtype)
    terminal = np.empty(m, np.bool_)
    done = np.empty(m, np.bool_)
    one = np.empty(m, np.bool_)
    terms = np.empty((m, cols.shape[0]))
    for i in range(m):
        k, r = lane[i], robot[i]
        x[i] = obs[k, r]
        terminal[i] = terminated[k, r]
        done[i] = terminated[k, r] or truncated[k, r]
        for c in range(cols.shape[0]):
            terms[i, c] = reward_terms[k, r, cols[c]]
        if learning[i]:
            one[i] = alone[i]
        else:
            left = 0
            for j in range(in_space.shape[1]):
                left += in_space[k, j]
            one[i] = left == 1
    return x, terminal, done, terms, one


@njit(cache=True)
def kept_rows(done, was, fresh, group, key, tables, base, states, allowed, applicable):
    """The rows of a group's last context call whose contexts the next selection keeps -- robot still
    flying (``~done``), lane not reset since (``~fresh[was]``) and still in this group (``group[was] ==
    key``) -- and the context arrays (``tables, base, states, allowed, applicable``) at those
    rows: ``(tables, base, states, allowed, applicable)``, the arrays themselves when every row is kept
    (what ``Context.take(keep)`` gives, in one call)."""
    m = done.shape[0]
    keep = np.empty(m, np.bool_)
    count = 0
    for i in range(m):
        k = was[i]
        keep[i] = not done[i] and not fresh[k] and group[k] == key
        count += keep[i]
    if count == m:
        return tables, base, states, allowed, applicable
    rows = np.empty(count, np.int64)
    o = 0
    for i in range(m):
        if keep[i]:
            rows[o] = i
            o += 1
    return tables[rows], base[rows], states[rows], allowed[rows], applicable[rows]


@njit(cache=True)
def merged(new, kept, fresh):
    """One context array of a group's rows: ``fresh`` (the new flights' rows, where ``new``) and ``kept`` (the
    others) interleaved in row order -- ``out[~new], out[new] = kept, fresh``."""
    out = np.empty((new.shape[0],) + kept.shape[1:], kept.dtype)
    a = b = 0
    for i in range(new.shape[0]):
        if new[i]:
            out[i] = fresh[b]
            b += 1
        else:
            out[i] = kept[a]
            a += 1
    return out
