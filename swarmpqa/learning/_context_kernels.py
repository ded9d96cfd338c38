"""Compiled context of the layered learner: observation rows -> states, allowed actions, applicable behaviours.

Each kernel is the loop form of numpy code elsewhere in this package and computes *the same floating-point
operations in the same order* (no fastmath, no reassociation), so a seeded run takes the same actions
whichever path ran (``tests/test_learning_golden.py``, ``tests/test_learning_compiled.py``):

* :func:`prepare` -- ``stack_observations``' conversion and checks, ``_kernels.static_weights`` and
  ``_kernels.features`` but the static repulsion ``F`` (which needs the weights' BLAS product first);
* :func:`context_fused` -- the rest of ``FeatureExtractor.values`` (the angles, with libm's ``atan2``, as
  turns, front and cone ranges), ``StateEncoder.encode``, ``Shield.safe``, ``ActionRules.allowed`` and
  ``FixedPriorityCoordinator.applicable`` (the numpy formulation's numbers where numpy's ``arctan2`` is
  libm's; ``swarmpqa.learning.compiled``).

``F = w @ away`` is the numpy formulation's BLAS product; its rounding decides the sign of an exactly
symmetric ``F``. :func:`static_repulsion` forms it as that product rounds, which depends on the rows it is
formed over: over two rows or more each entry is a fused multiply-add chain over the rays in order (BLAS's
matrix product), over one row a sum of pairs of plain products, four rays at a time (BLAS's matrix-vector
product). ``tests/test_learning_kernels.py`` checks both against numpy bit for bit.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from swarmpqa.learning._kernels import feature_row, static_weights

_INV_TWO_PI = 1.0 / (2 * math.pi)
_HIT_NOTHING = 0.0
_HIT_ROBOT = 3.0
STATIC, DYNAMIC, GOAL = 0, 1, 2  # behaviour kinds of ``context``'s ``kinds_at``


class ContextParams(NamedTuple):
    """The constants of :func:`_finish` (``CompiledStep`` builds them from the learner's components): the
    feature layout, the shield's geometry, the action rules, the state encoder's threshold groups and the
    coordinator's applicability table."""

    first_turn: int  # the first turn column of the feature values
    n_turns: int
    col_front: int  # the front_range and cone_range columns (minima over ``front`` / ``cone`` rays)
    col_cone: int
    shield: bool
    ranges0: int  # the observation's ranges, hit kinds, neighbours and neighbour mask
    kinds0: int
    n_rays: int
    nb0: int
    k_neighbors: int
    mask0: int
    any_turnaround: bool
    col_static_turn: int
    col_dynamic_turn: int  # -1 without the dynamic prior's column
    col_nb_present0: int
    goal: int  # goal approach's behaviour index, -1 without it
    order0: int  # the first behaviour of the coordinator's fallback order
    coord_col: int  # the coordinator state's output column
    n_behaviours: int
    n_actions: int
    n_outputs: int  # state columns: one per behaviour, the coordinator's, the prior rows
    n_groups: int  # threshold groups of the encoder
    max_range: float
    radius: float
    neighbor_range: float
    step_length: float
    need_static: float  # squared clearance the shield needs from an obstacle hit, and from a robot
    need_robot: float
    window: float  # the turn window of the action rules
    front: np.ndarray  # (F,) int64 front rays
    cone: np.ndarray  # (C,) int64 danger-cone rays
    kinds_at: np.ndarray  # (B,) int64 STATIC / DYNAMIC / GOAL per behaviour
    gout: np.ndarray  # (G,) int64 per threshold group: the output column, the value column, the weight
    gcol: np.ndarray
    gweight: np.ndarray
    gstart: np.ndarray  # (G + 1,) int64 group bounds into ``thresholds``
    bias: np.ndarray  # (n_outputs,) int64
    ray_cos: np.ndarray  # (R,) the rays' directions
    ray_sin: np.ndarray
    px: np.ndarray  # (A,) each action's next position relative to the robot
    py: np.ndarray
    thresholds: np.ndarray  # sorted within each group
    is_forward: np.ndarray  # (A,) bool: the forward actions of the rules
    is_goal_turn: np.ndarray  # (A,) bool: goal approach's actions
    mask_table: np.ndarray  # (S_c * B,) bool: the behaviours applicable per coordinator state


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``fma``: the hardware instruction, or libm's exact ``fma``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True)
def static_repulsion(w, away, alone, f):
    """``F = w @ away`` ``(n, 2)`` into ``f`` as numpy's BLAS product rounds it: rows where ``alone`` as a
    one-row product (pairs of plain products, four rays at a time, then the rest one by one), the others
    as a product of several rows (a fused multiply-add chain over the rays)."""
    n, r = w.shape
    for i in range(n):
        for j in range(2):
            acc = 0.0
            if alone[i]:
                k = 0
                while k + 4 <= r:
                    acc = acc + (w[i, k] * away[k, j] + w[i, k + 1] * away[k + 1, j])
                    acc = acc + (w[i, k + 2] * away[k + 2, j] + w[i, k + 3] * away[k + 3, j])
                    k += 4
                while k < r:
                    acc = acc + w[i, k] * away[k, j]
                    k += 1
            else:
                for k in range(r):
                    acc = _fma(w[i, k], away[k, j], acc)
            f[i, j] = acc
    return f


_NO_REF = np.zeros((0, 0))
_NO_INT = np.zeros(0, np.int64)

# ``prepare``'s flags
NOT_FINITE, BAD_ROBOT, REPEATED_ROBOT, SAME_AS_REF = 1, 2, 4, 8


@njit(cache=True)
def prepare(x, ref, robots, ref_robots, n_names, distinct, params):
    """Rows ``x`` as float64 (a copy) with their static repulsion weights ``w`` ``(n, R)``, feature values
    ``(n, C)`` (turn, front and cone columns to fill) and the angles' arguments ``yx`` ``(2, n, m)`` (``y``
    then ``x``; column 2, the static ``F``, to fill once ``F = w @ away`` is known), and flags:
    ``NOT_FINITE`` (a NaN or inf), ``BAD_ROBOT`` (an index outside ``[0, n_names)``), ``REPEATED_ROBOT``
    (an index twice, checked when ``distinct``), ``SAME_AS_REF`` (``x`` and ``robots`` equal ``ref`` and
    ``ref_robots`` bit for bit). ``params`` is ``FeatureExtractor``'s
    :class:`swarmpqa.learning._kernels.FeatureParams` (a plain tuple)."""
    (ranges0, kinds0, n_rays, speed_col, goal_dist_col, heading_col, goal_col, nb0, k_all, kd, mask0, want_dyn,
     n_cols, max_range, d_min, neighbor_range, diagonal, scale, two_radius, inv_neighbor_range, inv_range) = params
    n, d = x.shape
    out = np.empty((n, d))
    flags = 0
    same = ref.shape[0] == n and ref.shape[1] == d and ref_robots.shape[0] == n
    for i in range(n):
        for c in range(d):
            v = np.float64(x[i, c])
            out[i, c] = v
            if v - v != 0.0:
                flags |= NOT_FINITE
            if same and (v != ref[i, c] or np.signbit(v) != np.signbit(ref[i, c])):
                same = False
    seen = np.zeros(n_names if distinct else 0, np.bool_)
    for i in range(n):
        r = robots[i]
        if same and r != ref_robots[i]:
            same = False
        if r < 0 or r >= n_names:
            flags |= BAD_ROBOT
        elif distinct:
            if seen[r]:
                flags |= REPEATED_ROBOT
            seen[r] = True
    if same:
        flags |= SAME_AS_REF
    n_ang = 3 + kd + (1 if want_dyn else 0)
    w = static_weights(out, ranges0, kinds0, n_rays, max_range, d_min, inv_range)
    values = np.empty((n, n_cols))
    yx = np.empty((2, n, n_ang))
    for i in range(n):
        feature_row(out[i], params, values[i], yx[0, i], yx[1, i])
    return out, w, values, yx, flags


@njit(cache=True)
def _finish(x, values, angles, params):
    """States ``(n, K)``, allowed actions ``(n, B, A)`` and applicable behaviours ``(n, B)`` of the rows
    ``x``, from their feature ``values`` (turn, front and cone columns still to fill, filled here in place)
    and ``angles``; ``params`` is a :class:`ContextParams` (as a plain tuple: :mod:`swarmpqa._records`).

    The states are the encoder's integer-valued sums (``StateEncoder.encode``) counted in integers: exact,
    so equal to the float sums in any order.
    """
    (first_turn, n_turns, col_front, col_cone, shield, ranges0, kinds0, n_rays, nb0, k_neighbors, mask0,
     any_turnaround, col_static_turn, col_dynamic_turn, col_nb_present0, goal, order0, coord_col, n_behaviours,
     n_actions, n_outputs, n_groups, max_range, radius, neighbor_range, step_length, need_static, need_robot, window,
     front, cone, kinds_at, gout, gcol, gweight, gstart, bias, ray_cos, ray_sin, px, py, thresholds, is_forward,
     is_goal_turn, mask_table) = params
    nb, n_act, n_out, k_nb = n_behaviours, n_actions, n_outputs, k_neighbors
    col_dyn_turn, col_present0 = col_dynamic_turn, col_nb_present0
    n = x.shape[0]
    states = np.empty((n, n_out), np.int64)
    allowed = np.empty((n, nb, n_act), np.bool_)
    applicable = np.empty((n, nb), np.bool_)
    one = np.int64(1)
    every = (one << n_act) - one  # action sets as bit sets (at most 63 actions)
    forward = np.int64(0)
    goal_turns = np.int64(0)
    for a in range(n_act):
        forward |= np.int64(is_forward[a]) << a
        goal_turns |= np.int64(is_goal_turn[a]) << a
    for i in range(n):
        # the feature values' last columns (FeatureExtractor._compute); a turn is (angle / 2 pi) % 1, which
        # for |angle| <= pi is t + 1 below 0, else t + 0 (-0 -> +0), bit for bit
        for a in range(n_turns):
            t = angles[i, a] * _INV_TWO_PI
            values[i, first_turn + a] = t + 1.0 if t < 0.0 else t + 0.0
        values[i, col_front] = _min_at(values[i], front)
        values[i, col_cone] = _min_at(values[i], cone)
        # the states (StateEncoder.encode): per group of terms on one column with one weight, the number of
        # its (sorted) thresholds <= the value, found by bisection in long groups (a NaN passes none)
        for k in range(n_out):
            states[i, k] = bias[k]
        for g in range(n_groups):
            v = values[i, gcol[g]]
            lo, hi = gstart[g], gstart[g + 1]
            first = lo
            if hi - lo > 4:
                while lo < hi:
                    mid = (lo + hi) >> 1
                    if v >= thresholds[mid]:
                        lo = mid + 1
                    else:
                        hi = mid
            else:
                while lo < hi and v >= thresholds[lo]:
                    lo += 1
            states[i, gout[g]] += (lo - first) * gweight[g]
        # the shield (Shield.safe), as a bit set of actions
        safe = every
        if shield:
            for r in range(n_rays):
                kind = x[i, kinds0 + r]
                if kind == _HIT_NOTHING or kind == _HIT_ROBOT:
                    continue
                dist = x[i, ranges0 + r] * max_range + radius
                hx = dist * ray_cos[r]
                hy = dist * ray_sin[r]
                for a in range(n_act):
                    dx = hx - px[a]
                    dy = hy - py[a]
                    if dx * dx + dy * dy < need_static:
                        safe &= ~(one << a)
            for j in range(k_nb):
                if not x[i, mask0 + j] > 0.5:
                    continue
                b = nb0 + 4 * j
                qx = x[i, b] * neighbor_range + x[i, b + 2] * step_length
                qy = x[i, b + 1] * neighbor_range + x[i, b + 3] * step_length
                for a in range(n_act):
                    ex = qx - px[a]
                    ey = qy - py[a]
                    if ex * ex + ey * ey < need_robot:
                        safe &= ~(one << a)
        # the action rules (ActionRules.allowed)
        stuck = (safe & forward) == 0
        goal_safe = True
        for j in range(nb):
            kind = kinds_at[j]
            if kind == GOAL:
                base = goal_turns
                m = safe & base
                goal_safe = m != 0
            else:
                may_turn = stuck
                if not any_turnaround:
                    seen = False
                    turn = 0.0
                    if kind == STATIC:
                        turn = values[i, col_static_turn]
                        seen = values[i, col_front] < max_range
                    elif col_dyn_turn >= 0:
                        turn = values[i, col_dyn_turn]
                        seen = values[i, col_present0] > 0.5
                    may_turn = stuck or (seen and abs(turn - 0.5) <= window)
                base = every if (may_turn or any_turnaround) else forward
                m = safe & base
            if m == 0:  # the shield gives way, then the rule
                m = base if base != 0 else every
            for a in range(n_act):
                allowed[i, j, a] = (m >> a) & one != 0
        # the behaviours the coordinator may pick (FixedPriorityCoordinator.applicable)
        row = states[i, coord_col] * nb
        for j in range(nb):
            applicable[i, j] = mask_table[row + j]
        if goal >= 0 and not goal_safe:
            applicable[i, goal] = False
            some = False
            for j in range(nb):
                some = some or applicable[i, j]
            if not some:
                applicable[i, order0] = True
    return states, allowed, applicable


@njit(cache=True)
def _min_at(row, cols):
    """``row[cols].min()`` with numpy's NaN rule (a NaN, once met, is the minimum); ``inf`` for no columns."""
    lo = np.inf
    for t in range(cols.shape[0]):
        v = row[cols[t]]
        if v < lo or v != v:
            lo = v
    return lo


@njit(cache=True)
def context_fused(x, values, yx, f, params):
    """:func:`_finish` from ``prepare``'s ``yx`` and ``F = w @ away`` ``(n, 2)``: ``F`` (``+ 0.0``, so that
    ``-0`` reads as ``+0``) goes into column 2, and the angles are libm's ``atan2``."""
    n, m = yx.shape[1], yx.shape[2]
    angles = np.empty((n, m))
    for i in range(n):
        yx[0, i, 2] = f[i, 1] + 0.0
        yx[1, i, 2] = f[i, 0] + 0.0
        for a in range(m):
            angles[i, a] = math.atan2(yx[0, i, a], yx[1, i, a])
    return _finish(x, values, angles, params)


@njit(cache=True)
def atan2_all(y, x):
    """libm's ``atan2`` of every pair (the probe that compares it with numpy's ``arctan2``)."""
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = math.atan2(y[i], x[i])
    return out


@njit(cache=True)
def in_range(a, hi):
    """Whether every entry of the int array ``a`` lies in ``[0, hi)``."""
    for i in range(a.shape[0]):
        if a[i] < 0 or a[i] >= hi:
            return False
    return True


@njit(cache=True)
def context_rows(x, robots, n_names, alone, features, away, params):
    """:func:`prepare`, :func:`static_repulsion` and :func:`context_fused` in one call, for a caller that
    keeps no reference rows and has checked its robots (:class:`swarmpqa.learning.batch.LearnerBatch`):
    ``(states, allowed, applicable, flags)``; ``alone`` marks the rows whose learner has only them."""
    x64, w, values, yx, flags = prepare(x, _NO_REF, robots, _NO_INT, n_names, False, features)
    f = static_repulsion(w, away, alone, np.empty((w.shape[0], 2)))
    states, allowed, applicable = context_fused(x64, values, yx, f, params)
    return states, allowed, applicable, flags
