"""Compiled selection and update of the layered learner: which behaviour drives, which action it takes, and
the step's Q updates, in one to three kernel calls.

Each kernel is the loop form of numpy code elsewhere in this package and computes *the same floating-point
operations in the same order* (no fastmath, no reassociation), so a seeded run takes the same actions and
ends with the same tables whichever path ran (``tests/test_learning_golden.py``,
``tests/test_learning_compiled.py``):

* :func:`select` -- ``LayeredQAgent._select`` whole: the coordinator's choice (sampled, greedy or fixed
  priority, ``LearnedCoordinator.choose`` / ``FixedPriorityCoordinator.choose``), then the behaviours'
  (``BehaviourLayer.select``: ``MixedSelector.select`` in training, ``greedy_choice`` in evaluation),
  with libm's ``exp``, for platforms on which numpy's ``exp`` is libm's (``swarmpqa.learning.compiled``
  checks);
* elsewhere the same in steps around numpy's ``exp``: :func:`coordinator_logits`, :func:`choose`,
  :func:`sample_actions`, or for a small training batch :func:`all_logits` and :func:`choose_and_sample`;
* :func:`update` -- the behaviours' and the coordinator's batches of ``LayeredQAgent._update``
  (``QTable.batch_update``'s :func:`~swarmpqa.learning._kernels.q_update`).

The uniforms come from the learner's own generators, drawn here through the bit generator's C interface
(``next_double``, what ``Generator.random`` calls): the same numbers, in the order the numpy formulation
draws them (all the coordinator's, then all the behaviours'), and the generator's state moves on as there.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from swarmpqa.learning._kernels import q_update


@intrinsic
def _next_double(typingctx, fn, state):
    """``fn(state)``: a bit generator's ``next_double`` at address ``fn`` on its state at ``state``."""
    sig = types.float64(types.intp, types.intp)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.DoubleType(), [ptr]).as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], ptr)])

    return sig, codegen


@njit(cache=True)
def _uniforms(gen, n):
    """``n`` uniforms in [0, 1) from the generator ``gen`` = ``(next_double address, state address)``, as
    ``Generator.random(n)`` draws them; an empty array when ``gen[0]`` is 0."""
    out = np.empty(n if gen[0] != 0 else 0)
    for i in range(out.shape[0]):
        out[i] = _next_double(gen[0], gen[1])
    return out


@njit(cache=True)
def _sum(r):
    """``r.sum()`` as numpy adds a short contiguous row: sequentially below 8 values, else its pairwise
    scheme (eight running sums, combined in pairs, then the tail)."""
    m = r.shape[0]
    if m < 8:
        s = 0.0
        for a in range(m):
            s += r[a]
        return s
    acc = np.empty(8)
    for a in range(8):
        acc[a] = r[a]
    j = 8
    while j < m - (m % 8):
        for a in range(8):
            acc[a] += r[j + a]
        j += 8
    s = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    while j < m:
        s += r[j]
        j += 1
    return s


@njit(cache=True)
def _draw(r, u):
    """``strategies.sample`` of the weights ``r`` with the uniform ``u`` (``r`` becomes its CDF)."""
    acc = 0.0
    for a in range(r.shape[0]):
        acc += r[a]
        r[a] = acc
    level = u * acc
    for a in range(r.shape[0]):
        if r[a] >= level:
            return a
    return 0


@njit(cache=True)
def _mix_epsilon(r, ok, e):
    """``strategies.weights``' epsilon mix of the weights ``r``: ``(1 - e) r / sum(r) + e / width``, masked."""
    total = _sum(r)
    width = 0
    for a in range(r.shape[0]):
        width += 1 if ok[a] else 0
    for a in range(r.shape[0]):
        r[a] = ((1.0 - e) * r[a] / total + e / width) * (1.0 if ok[a] else 0.0)


@njit(cache=True)
def _floor(r, ok, f):
    """``strategies.weights``' floor: every allowed weight at least ``f`` of the row's total (np.maximum)."""
    low = _sum(r) * f
    for a in range(r.shape[0]):
        lo = low * (1.0 if ok[a] else 0.0)
        if not r[a] >= lo:  # np.maximum: NaN wins
            r[a] = lo if r[a] == r[a] else r[a]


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
def _coordinator_row(z, q, prior, ok, q_scale, prior_scale):
    """``strategies.weights`` of the coordinator up to its ``exp``: ``q_scale * Q``, plus the prior (times
    ``prior_scale`` unless it is 1; none when it is 0), masked at ``-inf``, minus the row's max, into ``z``."""
    mx = -np.inf
    for b in range(z.shape[0]):
        v = q[b] * q_scale
        if prior_scale != 0.0:
            v = v + (prior[b] if prior_scale == 1.0 else prior[b] * prior_scale)
        if not ok[b]:
            v = -np.inf
        z[b] = v
        if v > mx or v != v:
            mx = v
    for b in range(z.shape[0]):
        z[b] = z[b] - mx


@njit(cache=True)
def _behaviour_row(z, q, q_scale, uses_prior, prior, prior_scale, ok):
    """``MixedSelector.weights`` of one row up to its ``exp``: ``q_scale * Q (+ prior_scale * prior)``,
    masked at ``-inf``, minus the row's max, into ``z``."""
    mx = -np.inf
    for a in range(z.shape[0]):
        v = q[a] * q_scale
        if uses_prior:
            v = v + prior[a] * prior_scale
        if not ok[a]:
            v = -np.inf
        z[a] = v
        if v > mx or v != v:
            mx = v
    for a in range(z.shape[0]):
        z[a] = z[a] - mx


@njit(cache=True)
def _fixed(choice_table, s, ok, order):
    """``FixedPriorityCoordinator.choose``: the state's choice, else the first applicable in ``order``."""
    c = choice_table[s]
    if not ok[c]:
        c = order[0]
        for o in range(order.shape[0]):
            if ok[order[o]]:
                return order[o]
    return c


@njit(cache=True)
def coordinator_logits(q_rows, n_states, tables, states, coord_col, prior_table, use_prior, prior_scale, q_scale,
                       mask):
    """``(n, B)`` shifted logits of the learned coordinator (:func:`_coordinator_row`; no prior term unless
    ``use_prior``), for numpy's ``exp``."""
    n = tables.shape[0]
    nb = q_rows.shape[1]
    z = np.empty((n, nb))
    for i in range(n):
        s = states[i, coord_col]
        _coordinator_row(z[i], q_rows[tables[i] * n_states + s], prior_table[s], mask[i], q_scale,
                         prior_scale if use_prior else 0.0)
    return z


# coordinator modes
FIXED, SAMPLED, GREEDY = 0, 1, 2


@njit(cache=True)
def choose(coord_mode, p, gen_c, eps_c, applicable, choice_table, order, cq_rows, cn_rows, n_states_c, tables,
           states, prior_table, stochastic, q_rows, n_rows, base, allowed, q_scale, prior_scale, uses_prior, priors,
           gen_b, use_experienced, prior_tie):
    """Each robot's behaviour, then its behaviour's shifted logits ``(n, A)`` (``stochastic``, for numpy's
    ``exp`` and :func:`sample_actions`) or its greedy action (evaluation).

    The coordinator (``coord_mode``): ``FIXED`` -- the fixed-priority choice; ``SAMPLED`` -- drawn from
    ``p``, the ``exp`` of :func:`coordinator_logits` (overwritten), with the epsilon mix ``eps_c`` and
    uniforms of ``gen_c``; ``GREEDY`` -- the best experienced behaviour, ties to the prior. Behaviour ``j``
    of robot ``i`` reads Q row ``base[i] + states[i, j]`` and prior row ``states[i, j + B + 1]``; its greedy
    action is ``strategies.greedy_choice`` with uniforms of ``gen_b``, ties to the prior where
    ``prior_tie[j]``.
    """
    n = tables.shape[0]
    nb = allowed.shape[1]
    na = allowed.shape[2]
    u_c = _uniforms(gen_c, n) if coord_mode == SAMPLED else np.empty(0)
    u_b = np.empty(0) if stochastic else _uniforms(gen_b, n)
    behaviour = np.empty(n, np.int64)
    z = np.empty((n if stochastic else 0, na))
    actions = np.zeros(0 if stochastic else n, np.int64)
    for i in range(n):
        s = states[i, nb]
        if coord_mode == FIXED:
            c = _fixed(choice_table, s, applicable[i], order)
        elif coord_mode == SAMPLED:
            if eps_c != 0:
                _mix_epsilon(p[i], applicable[i], eps_c)
            c = _draw(p[i], u_c[i])
        else:
            r = tables[i] * n_states_c + s
            c = _greedy(cq_rows[r], applicable[i], cn_rows[r], True, prior_table[s], True, 0.0)
        behaviour[i] = c
        r = base[i] + states[i, c]
        pr = states[i, c + nb + 1]
        if stochastic:
            _behaviour_row(z[i], q_rows[r], q_scale[c], uses_prior, priors[pr], prior_scale[c], allowed[i, c])
        else:
            actions[i] = _greedy(q_rows[r], allowed[i, c], n_rows[r], use_experienced, priors[pr], prior_tie[c],
                                 u_b[i])
    return behaviour, z, actions


@njit(cache=True)
def _finish_draws(p, which, allowed, epsilon, floor, u, row0):
    """The behaviours' epsilon mix and floor (each for the whole batch when any row's behaviour has it, as
    ``strategies.weights``), then their draws: row ``i``'s weights are ``p[i, row0(i):row0(i) + A]``."""
    n = which.shape[0]
    na = allowed.shape[2]
    any_eps = False
    any_floor = False
    for i in range(n):
        any_eps = any_eps or epsilon[which[i]] != 0
        any_floor = any_floor or floor[which[i]] != 0
    out = np.empty(n, np.int64)
    for i in range(n):
        j = which[i]
        at = row0[j]
        r = p[i, at:at + na]
        if any_eps:
            _mix_epsilon(r, allowed[i, j], epsilon[j])
        if any_floor:
            _floor(r, allowed[i, j], floor[j])
        out[i] = _draw(r, u[i])
    return out


@njit(cache=True)
def sample_actions(p, which, allowed, epsilon, floor, gen):
    """From ``p``, the ``exp`` of :func:`choose`'s logits (overwritten): the rest of ``MixedSelector.select``
    (epsilon mix, floor, inverse-CDF draw) with uniforms of ``gen``."""
    return _finish_draws(p, which, allowed, epsilon, floor, _uniforms(gen, which.shape[0]),
                         np.zeros(allowed.shape[1], np.int64))


@njit(cache=True)
def all_logits(cq_rows, n_states_c, tables, states, prior_table, c_prior_scale, c_q_scale, applicable, q_rows, base,
               allowed, q_scale, prior_scale, uses_prior, priors):
    """A small training batch's logits, for one numpy ``exp``: row ``i`` holds the learned coordinator's
    shifted logits then, for every behaviour ``j``, the shifted logits ``j`` would have if it drove the
    robot (a behaviour's logits do not depend on the choice). ``(n, B + B * A)``."""
    n = tables.shape[0]
    nb = allowed.shape[1]
    na = allowed.shape[2]
    z = np.empty((n, nb + nb * na))
    for i in range(n):
        s = states[i, nb]
        _coordinator_row(z[i, :nb], cq_rows[tables[i] * n_states_c + s], prior_table[s], applicable[i], c_q_scale,
                         c_prior_scale)
        for j in range(nb):
            at = nb + j * na
            _behaviour_row(z[i, at:at + na], q_rows[base[i] + states[i, j]], q_scale[j], uses_prior,
                           priors[states[i, j + nb + 1]], prior_scale[j], allowed[i, j])
    return z


@njit(cache=True)
def choose_and_sample(p, gen_c, eps_c, applicable, allowed, epsilon, floor, gen_b):
    """From ``p``, the ``exp`` of :func:`all_logits` (overwritten): the coordinator's draws (epsilon mix
    ``eps_c``, uniforms of ``gen_c``), then the chosen behaviours' (uniforms of ``gen_b``). Returns
    ``(behaviour, actions)``."""
    n = p.shape[0]
    nb = allowed.shape[1]
    na = allowed.shape[2]
    u_c = _uniforms(gen_c, n)
    behaviour = np.empty(n, np.int64)
    for i in range(n):
        if eps_c != 0:
            _mix_epsilon(p[i, :nb], applicable[i], eps_c)
        behaviour[i] = _draw(p[i, :nb], u_c[i])
    row0 = nb + np.arange(nb) * na
    return behaviour, _finish_draws(p, behaviour, allowed, epsilon, floor, _uniforms(gen_b, n), row0)


@njit(cache=True)
def select(coord_mode, gen_c, eps_c, c_q_scale, c_prior_scale, applicable, choice_table, order, cq_rows, cn_rows,
           n_states_c, tables, states, prior_table, stochastic, q_rows, n_rows, base, allowed, q_scale, prior_scale,
           uses_prior, priors, epsilon, floor, gen_b, use_experienced, prior_tie):
    """``LayeredQAgent._select`` in one call, with libm's ``exp`` (see the module docstring): the behaviour
    and the action of every robot (the arguments as for :func:`choose` and :func:`sample_actions`)."""
    n = tables.shape[0]
    nb = allowed.shape[1]
    na = allowed.shape[2]
    u_c = _uniforms(gen_c, n) if coord_mode == SAMPLED else np.empty(0)
    u_b = _uniforms(gen_b, n)
    behaviour = np.empty(n, np.int64)
    zc = np.empty(nb)
    for i in range(n):
        s = states[i, nb]
        if coord_mode == FIXED:
            c = _fixed(choice_table, s, applicable[i], order)
        elif coord_mode == SAMPLED:
            _coordinator_row(zc, cq_rows[tables[i] * n_states_c + s], prior_table[s], applicable[i], c_q_scale,
                             c_prior_scale)
            for b in range(nb):
                zc[b] = math.exp(zc[b])
            if eps_c != 0:
                _mix_epsilon(zc, applicable[i], eps_c)
            c = _draw(zc, u_c[i])
        else:
            r = tables[i] * n_states_c + s
            c = _greedy(cq_rows[r], applicable[i], cn_rows[r], True, prior_table[s], True, 0.0)
        behaviour[i] = c
    if not stochastic:
        actions = np.empty(n, np.int64)
        for i in range(n):
            c = behaviour[i]
            r = base[i] + states[i, c]
            actions[i] = _greedy(q_rows[r], allowed[i, c], n_rows[r], use_experienced, priors[states[i, c + nb + 1]],
                                 prior_tie[c], u_b[i])
        return behaviour, actions
    z = np.empty((n, na))
    for i in range(n):
        c = behaviour[i]
        _behaviour_row(z[i], q_rows[base[i] + states[i, c]], q_scale[c], uses_prior, priors[states[i, c + nb + 1]],
                       prior_scale[c], allowed[i, c])
        for a in range(na):
            z[i, a] = math.exp(z[i, a])
    return behaviour, _finish_draws(z, behaviour, allowed, epsilon, floor, u_b, np.zeros(nb, np.int64))


@njit(cache=True)
def exp_all(z):
    """libm's ``exp`` of every value (the probe that compares it with numpy's ``exp``)."""
    out = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        out[i] = math.exp(z[i])
    return out


# behaviour-update modes of ``update``
NONE, EVERY, ACTIVE = 0, 1, 2


@njit(cache=True)
def update(qf, nf, n_actions, gamma, lr, unique, mode, cols, base, states, next_base, next_states, acts, terms,
           term_cols, terminal, next_allowed, coord, cqf, cnf, n_behaviours, n_states_c, tables, coord_col, behaviour,
           coord_rewards, coord_term, coord_weight, next_applicable, coord_gamma):
    """One step's Q updates (``LayeredQAgent._update``): the behaviours' -- every behaviour column of every
    robot (``EVERY``, transitions robot-major), the column ``cols[i]`` of robot ``i`` (``ACTIVE``) or none
    -- then, when ``coord``, the coordinator's; each through :func:`q_update` with the bootstrap max over
    the next step's allowed actions and applicable behaviours. The coordinator's rewards are
    ``coord_rewards``, or, when ``coord_term >= 0``, ``coord_weight * terms[:, coord_term]`` (the weighted sum
    of a single term: one product, exact whatever order a dot product would sum the zeros in)."""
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
        rewards = coord_rewards
        if coord_term >= 0:
            rewards = np.empty(n)
            for i in range(n):
                rewards[i] = terms[i, coord_term] * coord_weight
        q_update(cqf, cnf, n_behaviours, flat, next_rows, rewards, terminal, 1, next_applicable, valid_idx,
                 coord_gamma, lr, unique)
