"""Compiled step of the layered learner: context, selection and update, a few kernel calls per step.

Each kernel is the loop form of numpy code elsewhere in this package and computes *the same
floating-point operations in the same order* (no fastmath, no reassociation), so a seeded run takes the
same actions and ends with the same tables whichever path ran (``tests/test_learning_golden.py``):

* :func:`context` -- the end of ``FeatureExtractor.values`` (turn columns, front and cone ranges),
  ``StateEncoder.encode``, ``Shield.safe``, ``ActionRules.allowed`` and
  ``FixedPriorityCoordinator.applicable``;
* :func:`coordinator_logits` -- ``strategies.weights`` of ``LearnedCoordinator.choose`` up to its ``exp``;
* :func:`choose` -- the rest of the coordinator's choice (sampled, greedy or fixed priority), then the
  behaviours' logits (``MixedSelector.weights`` up to its ``exp``) or their greedy choice
  (``BehaviourLayer.select`` in evaluation);
* :func:`sample_actions` -- the rest of ``MixedSelector.select`` (epsilon mix, floor, inverse-CDF draw);
* :func:`update` -- the behaviours' and the coordinator's batches of ``LayeredQAgent._update``.

Three numpy calls stay outside, because their rounding depends on the BLAS or SIMD code numpy picks on
the machine: the static repulsion ``F = w @ away``, the angles' ``arctan2`` and each ``exp``. Random
numbers are never drawn here: the callers draw them with the learner's generators, in the order the
numpy path draws them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swarmpqa.learning._kernels import _row_sum, q_update

_INV_TWO_PI = 1.0 / (2 * math.pi)
_HIT_NOTHING = 0.0
_HIT_ROBOT = 3.0
STATIC, DYNAMIC, GOAL = 0, 1, 2  # behaviour kinds of ``context``'s ``kinds``

# the header of ``context``'s packed constants ``ci`` (ints; ``*0`` entries are offsets into ``ci``, ``cf``
# or ``cb``) and ``cf`` (floats); CompiledStep packs them, the names document the packing
CONTEXT_INTS = ("first_turn", "n_turns", "col_front", "col_cone", "shield", "ranges0", "kinds0", "n_rays", "nb0",
                "k_neighbors", "mask0", "any_turnaround", "col_static_turn", "col_dynamic_turn", "col_nb_present0",
                "goal", "order0", "coord_col", "n_behaviours", "n_actions", "n_outputs", "n_groups",
                "front0", "cone0", "cone1", "kinds_at", "gout0", "gcol0", "gweight0", "gstart0", "bias0",
                "cos0", "sin0", "px0", "py0", "thresholds0", "forward0", "goal_turns0", "mask_table0")
CONTEXT_FLOATS = ("max_range", "radius", "neighbor_range", "step_length", "need_static", "need_robot", "window")


@njit(cache=True)
def context(x, values, angles, ci, cf, cb):
    """States ``(n, K)``, allowed actions ``(n, B, A)`` and applicable behaviours ``(n, B)`` of stacked
    observations ``x``, from the feature kernel's ``values`` (turn, front and cone columns still to fill,
    filled here in place) and ``angles``. ``ci``, ``cf`` and ``cb`` pack the constants (int, float and
    bool; see ``CONTEXT_INTS`` and ``CompiledStep``), so that a call costs little to dispatch.

    The states are the encoder's integer-valued sums (``StateEncoder.encode``) counted in integers: exact,
    so equal to the float sums in any order.
    """
    first_turn, n_turns, col_front, col_cone, shield = ci[0], ci[1], ci[2], ci[3], ci[4] != 0
    ranges0, kinds0, n_rays, nb0, k_nb, mask0, any_turnaround = ci[5], ci[6], ci[7], ci[8], ci[9], ci[10], ci[11] != 0
    col_static_turn, col_dyn_turn, col_present0 = ci[12], ci[13], ci[14]
    goal, order0, coord_col, nb, n_act, n_out, n_groups = ci[15], ci[16], ci[17], ci[18], ci[19], ci[20], ci[21]
    front0, cone0, cone1, kinds_at, gout0, gcol0, gweight0, gstart0, bias0 = ci[22:31]
    cos0, sin0, px0, py0, thr0, forward0, goal_turns0, mask_table0 = ci[31:39]
    max_range, radius, neighbor_range, step_length = cf[0], cf[1], cf[2], cf[3]
    need_static, need_robot, window = cf[4], cf[5], cf[6]
    n = x.shape[0]
    states = np.empty((n, n_out), np.int64)
    allowed = np.empty((n, nb, n_act), np.bool_)
    applicable = np.empty((n, nb), np.bool_)
    one = np.int64(1)
    every = (one << n_act) - one  # action sets as bit sets (at most 63 actions)
    forward = np.int64(0)
    goal_turns = np.int64(0)
    for a in range(n_act):
        forward |= np.int64(cb[forward0 + a]) << a
        goal_turns |= np.int64(cb[goal_turns0 + a]) << a
    for i in range(n):
        # the feature values' last columns (FeatureExtractor._compute); a turn is (angle / 2 pi) % 1, which
        # for |angle| <= pi is t + 1 below 0, else t + 0 (-0 -> +0), bit for bit
        for a in range(n_turns):
            t = angles[i, a] * _INV_TWO_PI
            values[i, first_turn + a] = t + 1.0 if t < 0.0 else t + 0.0
        lo = np.inf
        for t in range(front0, cone0):
            v = values[i, ci[t]]
            if v < lo or v != v:
                lo = v
        values[i, col_front] = lo
        lo = np.inf
        for t in range(cone0, cone1):
            v = values[i, ci[t]]
            if v < lo or v != v:
                lo = v
        values[i, col_cone] = lo
        # the states (StateEncoder.encode): per group of terms on one column with one weight, the number of
        # its (sorted) thresholds <= the value, found by bisection in long groups (a NaN passes none)
        for k in range(n_out):
            states[i, k] = ci[bias0 + k]
        for g in range(n_groups):
            v = values[i, ci[gcol0 + g]]
            lo, hi = ci[gstart0 + g], ci[gstart0 + g + 1]
            first = lo
            if hi - lo > 4:
                while lo < hi:
                    mid = (lo + hi) >> 1
                    if v >= cf[thr0 + mid]:
                        lo = mid + 1
                    else:
                        hi = mid
            else:
                while lo < hi and v >= cf[thr0 + lo]:
                    lo += 1
            states[i, ci[gout0 + g]] += (lo - first) * ci[gweight0 + g]
        # the shield (Shield.safe), as a bit set of actions
        safe = every
        if shield:
            for r in range(n_rays):
                kind = x[i, kinds0 + r]
                if kind == _HIT_NOTHING or kind == _HIT_ROBOT:
                    continue
                dist = x[i, ranges0 + r] * max_range + radius
                hx = dist * cf[cos0 + r]
                hy = dist * cf[sin0 + r]
                for a in range(n_act):
                    dx = hx - cf[px0 + a]
                    dy = hy - cf[py0 + a]
                    if dx * dx + dy * dy < need_static:
                        safe &= ~(one << a)
            for j in range(k_nb):
                if not x[i, mask0 + j] > 0.5:
                    continue
                b = nb0 + 4 * j
                qx = x[i, b] * neighbor_range + x[i, b + 2] * step_length
                qy = x[i, b + 1] * neighbor_range + x[i, b + 3] * step_length
                for a in range(n_act):
                    ex = qx - cf[px0 + a]
                    ey = qy - cf[py0 + a]
                    if ex * ex + ey * ey < need_robot:
                        safe &= ~(one << a)
        # the action rules (ActionRules.allowed)
        stuck = (safe & forward) == 0
        goal_safe = True
        for j in range(nb):
            kind = ci[kinds_at + j]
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
        row = mask_table0 + states[i, coord_col] * nb
        for j in range(nb):
            applicable[i, j] = cb[row + j]
        if goal >= 0 and not goal_safe:
            applicable[i, goal] = False
            some = False
            for j in range(nb):
                some = some or applicable[i, j]
            if not some:
                applicable[i, order0] = True
    return states, allowed, applicable


@njit(cache=True)
def coordinator_logits(q_rows, n_states, tables, states, coord_col, prior_table, use_prior, prior_scale, q_scale,
                       mask):
    """``(n, B)`` shifted logits of the learned coordinator: ``q_scale * Q + prior`` (``prior * prior_scale``
    unless the scale is 1), masked actions at ``-inf``, minus each row's max (``strategies.weights`` up to
    its ``exp``, which the caller takes with numpy)."""
    n = tables.shape[0]
    nb = q_rows.shape[1]
    z = np.empty((n, nb))
    for i in range(n):
        s = states[i, coord_col]
        r = tables[i] * n_states + s
        mx = -np.inf
        for b in range(nb):
            v = q_rows[r, b] * q_scale
            if use_prior:
                v = v + (prior_table[s, b] if prior_scale == 1.0 else prior_table[s, b] * prior_scale)
            if not mask[i, b]:
                v = -np.inf
            z[i, b] = v
            if v > mx or v != v:
                mx = v
        for b in range(nb):
            z[i, b] = z[i, b] - mx
    return z


@njit(cache=True)
def _draw(p, i, u):
    """``strategies.sample`` of row ``i`` of the weights ``p`` (``p`` becomes the row's CDF)."""
    acc = 0.0
    for a in range(p.shape[1]):
        acc += p[i, a]
        p[i, a] = acc
    level = u * acc
    for a in range(p.shape[1]):
        if p[i, a] >= level:
            return a
    return 0


@njit(cache=True)
def _candidate(ok, counts, use_experienced, anyc, a):
    """Whether action ``a`` competes in ``_greedy``: allowed, and experienced unless nothing is."""
    return ok[a] and (not anyc or not use_experienced or counts[a] > 0)


@njit(cache=True)
def _greedy(q, ok, counts, use_experienced, prior, use_prior, u):
    """``strategies.greedy_choice`` of one row: Q-values ``q``, allowed actions ``ok``, the experienced ones
    (``counts > 0``) when ``use_experienced``; ties to the best ``prior`` when ``use_prior``, else drawn
    with the uniform ``u``. A row with no experienced allowed action ties all its allowed actions at 0."""
    na = q.shape[0]
    anyc = False
    for a in range(na):
        anyc = anyc or (ok[a] and (not use_experienced or counts[a] > 0))
    zmax = -np.inf
    for a in range(na):
        if _candidate(ok, counts, use_experienced, anyc, a):
            z = q[a] if anyc else 0.0
            if z > zmax or z != z:
                zmax = z
    count = 0
    best = -np.inf
    pick = -1
    for a in range(na):
        if _candidate(ok, counts, use_experienced, anyc, a) and (q[a] if anyc else 0.0) == zmax:
            count += 1
            if use_prior and (pick < 0 or prior[a] > best):
                best, pick = prior[a], a
    if use_prior:
        return max(pick, 0)
    rank = min(np.int64(u * count), count - 1)
    for a in range(na):
        if _candidate(ok, counts, use_experienced, anyc, a) and (q[a] if anyc else 0.0) == zmax:
            if rank <= 0:
                return a
            rank -= 1
    return 0


@njit(cache=True)
def _mix_epsilon(p, i, ok, e):
    """``strategies.weights``' epsilon mix of row ``i``: ``(1 - e) p / sum(p) + e / width``, masked."""
    total = _row_sum(p, i)
    width = 0
    for a in range(p.shape[1]):
        width += 1 if ok[a] else 0
    for a in range(p.shape[1]):
        p[i, a] = ((1.0 - e) * p[i, a] / total + e / width) * (1.0 if ok[a] else 0.0)


# coordinator modes of ``choose``
FIXED, SAMPLED, GREEDY = 0, 1, 2


@njit(cache=True)
def choose(coord_mode, p, u_c, eps_c, applicable, choice_table, order, cq_rows, cn_rows, n_states_c, tables,
           states, coord_col, prior_table, stochastic, q_rows, n_rows, base, allowed, q_scale, prior_scale,
           uses_prior, priors, u_b, use_experienced, prior_tie):
    """Each robot's behaviour, then its behaviour's shifted logits ``(n, A)`` (``stochastic``) or its greedy
    action (evaluation).

    The coordinator (``coord_mode``): ``FIXED`` -- the fixed-priority choice of the state, or the first
    applicable behaviour in ``order``; ``SAMPLED`` -- drawn from ``p``, the ``exp`` of
    :func:`coordinator_logits` (overwritten), with the epsilon mix ``eps_c`` and the uniforms ``u_c``;
    ``GREEDY`` -- the best experienced behaviour, ties to the prior. The behaviour ``j`` of robot ``i``
    reads Q row ``base[i] + states[i, j]`` and prior row ``states[i, j + B + 1]`` of ``priors``; its
    logits are ``q_scale[j] * Q + prior_scale[j] * prior`` (the prior term only where ``uses_prior``),
    masked by ``allowed[i, j]``. The greedy action is ``strategies.greedy_choice`` with the uniforms
    ``u_b``; ties go to the prior where ``prior_tie[j]``.
    """
    n = tables.shape[0]
    nb = allowed.shape[1]
    na = allowed.shape[2]
    behaviour = np.empty(n, np.int64)
    z = np.empty((n if stochastic else 0, na))
    actions = np.zeros(0 if stochastic else n, np.int64)
    any_eps = eps_c != 0
    for i in range(n):
        s = states[i, coord_col]
        if coord_mode == FIXED:
            c = choice_table[s]
            if not applicable[i, c]:
                c = order[0]
                for o in range(order.shape[0]):
                    if applicable[i, order[o]]:
                        c = order[o]
                        break
        elif coord_mode == SAMPLED:
            if any_eps:
                _mix_epsilon(p, i, applicable[i], eps_c)
            c = _draw(p, i, u_c[i])
        else:
            r = tables[i] * n_states_c + s
            c = _greedy(cq_rows[r], applicable[i], cn_rows[r], True, prior_table[s], True, 0.0)
        behaviour[i] = c
        r = base[i] + states[i, c]
        pr = states[i, c + nb + 1]
        if stochastic:
            mx = -np.inf
            for a in range(na):
                v = q_rows[r, a] * q_scale[c]
                if uses_prior:
                    v = v + priors[pr, a] * prior_scale[c]
                if not allowed[i, c, a]:
                    v = -np.inf
                z[i, a] = v
                if v > mx or v != v:
                    mx = v
            for a in range(na):
                z[i, a] = z[i, a] - mx
        else:
            actions[i] = _greedy(q_rows[r], allowed[i, c], n_rows[r], use_experienced, priors[pr], prior_tie[c],
                                 u_b[i])
    return behaviour, z, actions


@njit(cache=True)
def sample_actions(p, which, allowed, epsilon, floor, u):
    """From ``p``, the ``exp`` of :func:`choose`'s logits (overwritten): the epsilon mix and the floor of
    ``strategies.weights`` (each applied to the whole batch when any row's behaviour has it, as there),
    then the inverse-CDF draw with the uniforms ``u``."""
    n, na = p.shape
    any_eps = False
    any_floor = False
    for i in range(n):
        any_eps = any_eps or epsilon[which[i]] != 0
        any_floor = any_floor or floor[which[i]] != 0
    out = np.empty(n, np.int64)
    for i in range(n):
        j = which[i]
        ok = allowed[i, j]
        if any_eps:
            _mix_epsilon(p, i, ok, epsilon[j])
        if any_floor:
            low = _row_sum(p, i) * floor[j]
            for a in range(na):
                lo = low * (1.0 if ok[a] else 0.0)
                if not p[i, a] >= lo:  # np.maximum: NaN wins
                    p[i, a] = lo if p[i, a] == p[i, a] else p[i, a]
        out[i] = _draw(p, i, u[i])
    return out


# behaviour-update modes of ``update``
NONE, EVERY, ACTIVE = 0, 1, 2


@njit(cache=True)
def update(qf, nf, n_actions, gamma, lr, unique, mode, cols, base, states, next_base, next_states, acts, terms,
           term_cols, terminal, next_allowed, coord, cqf, cnf, n_behaviours, n_states_c, tables, coord_col, behaviour,
           coord_rewards, next_applicable, coord_gamma):
    """One step's Q updates (``LayeredQAgent._update``): the behaviours' -- every behaviour column of every
    robot (``EVERY``, transitions robot-major), the column ``cols[i]`` of robot ``i`` (``ACTIVE``) or none
    -- then, when ``coord``, the coordinator's; each through :func:`q_update` with the bootstrap max over
    the next step's allowed actions and applicable behaviours."""
    n = base.shape[0]
    nb = term_cols.shape[0]
    if mode != NONE:
        group = nb if mode == EVERY else 1
        m = n * group
        flat = np.empty(m, np.int64)
        next_rows = np.empty(m, np.int64)
        rewards = np.empty(m)
        valid_idx = np.empty(m, np.int64)
        for t in range(m):
            i = t // group
            j = t % group if mode == EVERY else cols[i]
            flat[t] = (base[i] + states[i, j]) * n_actions + acts[i]
            next_rows[t] = next_base[i] + next_states[i, j]
            rewards[t] = terms[i, term_cols[j]]
            valid_idx[t] = i * nb + j
        q_update(qf, nf, n_actions, flat, next_rows, rewards, terminal, group,
                 next_allowed.reshape(n * nb, n_actions), valid_idx, gamma, lr, unique)
    if coord:
        flat = np.empty(n, np.int64)
        next_rows = np.empty(n, np.int64)
        valid_idx = np.empty(n, np.int64)
        for i in range(n):
            row = tables[i] * n_states_c
            flat[i] = (row + states[i, coord_col]) * n_behaviours + behaviour[i]
            next_rows[i] = row + next_states[i, coord_col]
            valid_idx[i] = i
        q_update(cqf, cnf, n_behaviours, flat, next_rows, coord_rewards, terminal, 1, next_applicable, valid_idx,
                 coord_gamma, lr, unique)
