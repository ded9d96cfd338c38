"""Compiled hot path of the layered Q-learner (numba, cached on disk after the first call).

Each kernel is the loop form of a batch of small numpy operations elsewhere in this package, written
so that it computes *the same floating-point operations in the same order* (no fastmath, no
reassociation): the states, the draws and the Q updates of a seeded run do not depend on which path
ran. The reference numpy code stays where it was (it documents the maths and serves the tests):

* :func:`static_weights`, :func:`features`, :func:`fill_turns` --
  :meth:`swarmpqa.learning.features.FeatureExtractor.__call__` (values and angles);
* :func:`encode` -- :meth:`swarmpqa.learning.discretize.StateEncoder.__call__`;
* :func:`q_update` -- :meth:`swarmpqa.learning.qtable.QTable.targets` then
  :meth:`~swarmpqa.learning.qtable.QTable.apply`.

The learner's whole step (context, selection, update) is in :mod:`swarmpqa.learning._step_kernels`.

Random numbers are never drawn here: the callers draw their uniforms with their own generators and pass
them in, so the generators are consumed exactly as by the numpy path.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

_INV_TWO_PI = 1.0 / (2 * math.pi)
_HIT_ROBOT = 3.0


class FeatureParams(NamedTuple):
    """The constants of the feature kernels (:func:`features`, ``_context_kernels.prepare``): the observation
    layout's columns, the feature matrix's width and the sensor geometry (``FeatureExtractor`` builds it)."""

    ranges0: int  # the observation's first range, hit kind, speed, goal distance, heading, goal columns
    kinds0: int
    n_rays: int
    speed_col: int
    goal_dist_col: int
    heading_col: int
    goal_col: int
    nb0: int  # its first neighbour column
    k_all: int  # neighbour slots in the observation
    kd: int  # neighbours the features describe
    mask0: int  # its neighbour mask
    want_dyn: bool  # the dynamic prior's repulsion angle is wanted
    n_cols: int  # feature columns
    max_range: float
    d_min: float
    neighbor_range: float
    diagonal: float
    scale: float  # predict * step_length / neighbor_range: a neighbour's predicted offset per velocity unit
    two_radius: float
    inv_neighbor_range: float
    inv_range: float  # 1 / max_range


class Table(NamedTuple):
    """A Q table as the kernels see it (:meth:`swarmpqa.learning.qtable.QTable.record`)."""

    q_flat: np.ndarray  # (tables * n_states * n_actions,) the values, row-major
    n_flat: np.ndarray  # the same shape: visit counts
    n_actions: int
    n_states: int  # rows per table
    gamma: float


@njit(cache=True)
def static_weights(x, ranges0, kinds0, n_rays, max_range, d_min, inv_range):
    """``(n, R)`` repulsion weights ``1 / max(range, d_min) - 1 / max_range`` (robot hits read as clear).

    The caller forms ``F = w @ away`` with numpy: BLAS sums the rays in its own order, and the direction
    of a symmetric ``F`` (an exact zero component) depends on that order.
    """
    n = x.shape[0]
    w = np.empty((n, n_rays))
    for i in range(n):
        for r in range(n_rays):
            v = max_range if x[i, kinds0 + r] == _HIT_ROBOT else x[i, ranges0 + r] * max_range
            w[i, r] = 1.0 / max(v, d_min) - inv_range
    return w


@njit(cache=True)
def feature_row(row, params, values, ys, xs):
    """One observation ``row``'s feature values ``values`` ``(C,)`` (turn, front and cone columns left to
    fill) and the ``(y, x)`` arguments ``ys``, ``xs`` ``(3 + kd [+ 1],)`` of its angles (column 2, the static
    repulsion ``F``, left to the caller); returns whether no neighbour repels it (the dynamic prior's
    clear flag; True without that prior). ``params`` is a :class:`FeatureParams` (a plain tuple)."""
    (ranges0, kinds0, n_rays, speed_col, goal_dist_col, heading_col, goal_col, nb0, k_all, kd, mask0, want_dyn,
     n_cols, max_range, d_min, neighbor_range, diagonal, scale, two_radius, inv_neighbor_range, inv_range) = params
    n_ang = 3 + kd + (1 if want_dyn else 0)
    mn = np.inf
    for r in range(n_rays):  # the ranges, robots read as clear
        v = max_range if row[kinds0 + r] == _HIT_ROBOT else row[ranges0 + r] * max_range
        values[r] = v
        if v < mn:
            mn = v
    ys[0] = row[heading_col + 1]
    xs[0] = row[heading_col]
    ys[1] = row[goal_col + 1]
    xs[1] = row[goal_col]
    c = n_rays
    values[c] = mn
    values[c + 1] = row[speed_col]
    values[c + 2] = row[goal_dist_col] * diagonal
    for j in range(kd):
        b = nb0 + 4 * j
        ys[3 + j] = row[b + 1]
        xs[3 + j] = row[b]
    clear = True
    if want_dyn:
        dx = 0.0
        dy = 0.0
        for j in range(k_all):
            b = nb0 + 4 * j
            px = row[b] + scale * row[b + 2]
            py = row[b + 1] + scale * row[b + 3]
            pd = math.hypot(px, py)
            gap = max(pd * neighbor_range - two_radius, d_min)
            wd = 1.0 / gap - inv_neighbor_range if row[mask0 + j] > 0.5 else 0.0
            wd = max(wd, 0.0)
            m = max(pd, 1e-9)
            dx += wd * px / m
            dy += wd * py / m
        dx = -dx + 0.0
        dy = -dy + 0.0
        ys[n_ang - 1] = dy
        xs[n_ang - 1] = dx
        clear = not (abs(dx) > 0 or abs(dy) > 0)
    c = n_rays + 3 + n_ang
    if kd:
        for j in range(kd):
            b = nb0 + 4 * j
            values[c + j] = math.hypot(row[b], row[b + 1]) * neighbor_range
            values[c + kd + j] = 1.0 if (row[b] * row[b + 2] + row[b + 1] * row[b + 3]) < 0 else 0.0
            values[c + 2 * kd + j] = row[mask0 + j]
        values[c + 3 * kd] = values[c] if row[mask0] > 0.5 else np.inf
    else:
        values[c] = np.inf
    return clear


@njit(cache=True)
def features(x, f, params):
    """From observations ``x`` and the static repulsion ``f`` ``(n, 2)``: the feature values ``(n, C)``
    without the turn columns, the ``(y, x)`` arguments ``(n, 3 + kd [+ 1])`` of the angles, and the
    dynamic-clear flags ``(n,)`` (:func:`feature_row` of every row). ``params`` is ``FeatureExtractor``'s
    :class:`FeatureParams` (a plain tuple).

    The angles themselves come from numpy's ``arctan2`` (its vectorised implementation rounds differently
    from libm's ``atan2`` in the last bit), then :func:`turns_and_states` finishes the values.
    """
    (ranges0, kinds0, n_rays, speed_col, goal_dist_col, heading_col, goal_col, nb0, k_all, kd, mask0, want_dyn,
     n_cols, max_range, d_min, neighbor_range, diagonal, scale, two_radius, inv_neighbor_range, inv_range) = params
    n = x.shape[0]
    n_ang = 3 + kd + (1 if want_dyn else 0)
    values = np.empty((n, n_cols))
    ys_all = np.empty((n, n_ang))
    xs_all = np.empty((n, n_ang))
    dyn_clear = np.ones(n, np.bool_)
    for i in range(n):
        ys, xs = ys_all[i], xs_all[i]
        dyn_clear[i] = feature_row(x[i], params, values[i], ys, xs)
        ys[2] = f[i, 1] + 0.0
        xs[2] = f[i, 0] + 0.0
    return values, ys_all, xs_all, dyn_clear


@njit(cache=True)
def fill_turns(values, angles, first):
    """Write the angles as turns, ``(angle / 2 pi) % 1``, into columns ``first..`` of ``values``."""
    n, m = angles.shape
    for i in range(n):
        for a in range(m):
            values[i, first + a] = (angles[i, a] * _INV_TWO_PI) % 1.0


@njit(cache=True)
def encode(values, cols, thresholds, term_col, term_weight, bias):
    """``(n, K)`` int64 states: ``bias[k] + sum(term_weight[t] * [values[:, cols[t]] >= thresholds[t]])``
    over the terms ``t`` of column ``k = term_col[t]`` (integer-valued sums: exact in any order)."""
    n = values.shape[0]
    n_terms = cols.shape[0]
    k = bias.shape[0]
    out = np.empty((n, k), np.int64)
    acc = np.empty(k)
    for i in range(n):
        for j in range(k):
            acc[j] = 0.0
        for t in range(n_terms):  # branch-free: adding weight * 0.0 leaves an integer sum unchanged
            acc[term_col[t]] += term_weight[t] * (1.0 if values[i, cols[t]] >= thresholds[t] else 0.0)
        for j in range(k):
            out[i, j] = np.int64(acc[j] + bias[j])
    return out


@njit(cache=True)
def table_shape(table):
    """``(n_actions, n_states)`` of a :class:`Table` record."""
    q_flat, n_flat, n_actions, n_states, gamma = table
    return n_actions, n_states


@njit(cache=True)
def q_update(table, flat, next_rows, rewards, terminal, group, valid, valid_idx, lr, unique):
    """One batch of Q updates (``QTable.targets`` then ``QTable.apply``) on ``table`` (a :class:`Table`, as a
    plain tuple: :mod:`swarmpqa._records`).

    Transition ``t`` moves entry ``flat[t]`` towards ``rewards[t] + gamma * max Q(next_rows[t], .)``
    (the max over the actions ``valid[valid_idx[t]]`` allows, with no bootstrap where
    ``terminal[t // group]``). Every target is read before any entry changes. ``lr <= 0`` means the
    visit-count rate ``1 / (1 + n)``, else the constant rate ``lr``; an entry that several transitions of
    the batch hit (``unique`` false) takes them at once, as ``QTable.apply`` does: the visit-count rate
    averages them into the running mean, the constant rate moves ``1 - (1 - lr)^k`` of the way to their mean.
    """
    q_flat, n_flat, n_actions, n_states, gamma = table
    qf, nf = q_flat, n_flat
    m = flat.shape[0]
    target = np.empty(m)
    masked = valid.shape[0] > 0
    for t in range(m):
        if terminal[t // group]:
            boot = 0.0
        else:
            b = next_rows[t] * n_actions
            boot = -np.inf
            for a in range(n_actions):
                if masked and not valid[valid_idx[t], a]:
                    continue
                v = qf[b + a]
                if v > boot or (v != v):
                    boot = v
        target[t] = rewards[t] + gamma * boot
    if unique:
        for t in range(m):
            f = flat[t]
            visits = nf[f] + 1
            nf[f] = visits
            q_old = qf[f]
            step = (1.0 / (1.0 + visits)) if lr <= 0 else lr
            qf[f] = q_old + step * (target[t] - q_old)
        return
    q_old = np.empty(m)
    n_old = np.empty(m, nf.dtype)
    for t in range(m):
        q_old[t] = qf[flat[t]]
        n_old[t] = nf[flat[t]]
    for t in range(m):
        nf[flat[t]] += 1
    if lr > 0:  # QTable.apply's constant-rate formula, in its operation order
        for t in range(m):
            qf[flat[t]] = 0.0
        for t in range(m):
            qf[flat[t]] += target[t]
        out = np.empty(m)
        for t in range(m):
            k = nf[flat[t]] - n_old[t]
            keep = (1.0 - lr) ** float(k)
            out[t] = keep * q_old[t] + (1.0 - keep) * qf[flat[t]] / k
        for t in range(m):
            qf[flat[t]] = out[t]
        return
    for t in range(m):
        qf[flat[t]] = q_old[t] * (n_old[t] + 1)
    for t in range(m):
        qf[flat[t]] += target[t]
    out = np.empty(m)
    for t in range(m):
        out[t] = qf[flat[t]] / (nf[flat[t]] + 1)
    for t in range(m):
        qf[flat[t]] = out[t]
