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
from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from swarmpqa.learning._kernels import q_update, table_shape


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
def _row_uniforms(gens, group):
    """One uniform in [0, 1) per row, row ``i`` from generator ``gens[group[i]]`` (``(next_double address,
    state address)``), rows in order: each generator moves on as ``Generator.random(k)`` would for its ``k``
    rows. An empty array when ``gens`` is empty."""
    n = group.shape[0] if gens.shape[0] else 0
    out = np.empty(n)
    for i in range(n):
        g = group[i]
        out[i] = _next_double(gens[g, 0], gens[g, 1])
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
    for b in range(z.shape[0]):
        v = q[b] * q_scale
        if prior_scale != 0.0:
            v = v + (prior[b] if prior_scale == 1.0 else prior[b] * prior_scale)
        z[b] = v
    _mask_and_shift(z, ok)


@njit(cache=True)
def _behaviour_row(z, q, q_scale, uses_prior, prior, prior_scale, fade, ok):
    """``MixedSelector.weights`` of one row up to its ``exp``: ``q_scale * Q (+ prior_scale * fade * prior)``,
    masked at ``-inf``, minus the row's max, into ``z`` (``fade``: the fading prior's factor, 1.0 for none;
    a product with 1.0 is exact)."""
    for a in range(z.shape[0]):
        v = q[a] * q_scale
        if uses_prior:
            v = v + (prior[a] * fade) * prior_scale
        z[a] = v
    _mask_and_shift(z, ok)


@njit(cache=True)
def _mask_and_shift(z, ok):
    """The end of a softmax row's logits: ``-inf`` where not ``ok``, then minus the row's max (a NaN, once
    seen, is the max, so it spreads as numpy's ``max`` spreads it)."""
    mx = -np.inf
    for i in range(z.shape[0]):
        if not ok[i]:
            z[i] = -np.inf
        v = z[i]
        if v > mx or v != v:
            mx = v
    for i in range(z.shape[0]):
        z[i] = z[i] - mx


@njit(cache=True)
def _fade(counts, c):
    """The fading prior's factor of a Q row visited ``sum(counts)`` times: ``c / (c + visits)``
    (``BehaviourLayer.select``); 1.0 when ``c`` is 0 (no fading)."""
    if c == 0.0:
        return 1.0
    visits = np.int64(0)
    for a in range(counts.shape[0]):
        visits += counts[a]
    return c / (c + visits)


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


# coordinator modes
FIXED, SAMPLED, GREEDY, SUBTASK = 0, 1, 2, 3


class Coordination(NamedTuple):
    """How the coordinator picks the driving behaviour (``CompiledStep`` builds it from the coordinator).

    ``mode``: ``FIXED`` -- the fixed-priority choice (``choice_table``, falling back along ``order``);
    ``SAMPLED`` -- drawn from the learned coordinator's weights (``q_scale * Q + prior_scale * prior``,
    epsilon mix ``epsilon``); ``GREEDY`` -- its best experienced behaviour, ties to the prior; ``SUBTASK``
    -- two-phase pre-training's rule: ``choice_table`` is the sub-task's choice per state, and where it
    names goal approach without an allowed action, behaviour ``fallback`` drives (none when ``-1``).
    """

    mode: int
    epsilon: float
    q_scale: float
    prior_scale: float
    choice_table: np.ndarray  # (S_c,) int64 behaviour per coordinator state
    order: np.ndarray  # (B,) int64 fallback order: static, dynamic, goal
    prior_table: np.ndarray  # (S_c, B) prior logits
    n_states: int  # coordinator states per table
    goal: int  # goal approach's index, -1 without it
    fallback: int  # SUBTASK's behaviour where goal approach has no action


class Selection(NamedTuple):
    """How a behaviour picks its action (``MixedSelector``'s per-behaviour constants and the evaluation rule).

    Training (``stochastic``) draws from ``q_scale * Q + prior_scale * prior`` with the epsilon mix and the
    floor of each behaviour's strategy, the prior faded by ``fade`` (``prior_fade``; 0: never fades);
    evaluation takes the greedy action among the experienced allowed ones (``experienced``), ties to the
    prior where ``prior_tie`` else drawn.
    """

    q_scale: np.ndarray  # (B,)
    prior_scale: np.ndarray  # (B,)
    epsilon: np.ndarray  # (B,)
    floor: np.ndarray  # (B,)
    uses_prior: bool
    fade: float
    priors: np.ndarray  # (P, A) stacked prior rows of every behaviour
    prior_tie: np.ndarray  # (B,) bool
    experienced: bool


class TableRows(NamedTuple):
    """The Q rows the selection reads: the behaviours' and the coordinator's values and visit counts."""

    q_rows: np.ndarray  # (tables * S, A)
    n_rows: np.ndarray  # (tables * S, A)
    cq_rows: np.ndarray  # (tables * S_c, B); empty when the coordinator does not learn
    cn_rows: np.ndarray  # (tables * S_c, B)


class Draws(NamedTuple):
    """Where the selection's uniforms come from: generator handles per learner and each row's learner."""

    gens_c: np.ndarray  # (L, 2) the coordinators' generators (unused unless it samples)
    gens_b: np.ndarray  # (L, 2) the behaviours' generators
    group: np.ndarray  # (m,) int64 the learner of each row


@njit(cache=True)
def _mode(coord):
    """The :class:`Coordination` record's ``mode``."""
    mode, epsilon, q_scale, prior_scale, choice_table, order, prior_table, n_states, goal, fallback = coord
    return mode


@njit(cache=True)
def _choose_behaviour(coord, i, s, applicable, cq_rows, cn_rows, table, u):
    """Row ``i``'s driving behaviour in coordinator state ``s`` (see :class:`Coordination`)."""
    mode, epsilon, q_scale, prior_scale, choice_table, order, prior_table, n_states, goal, fallback = coord
    ok = applicable[i]
    if mode == FIXED:
        return _fixed(choice_table, s, ok, order)
    if mode == SUBTASK:
        c = choice_table[s]
        if c == goal and fallback >= 0 and not ok[c]:
            return fallback
        return c
    r = table * n_states + s
    if mode == GREEDY:
        return _greedy(cq_rows[r], ok, cn_rows[r], True, prior_table[s], True, 0.0)
    nb = ok.shape[0]
    zc = np.empty(nb)
    _coordinator_row(zc, cq_rows[r], prior_table[s], ok, q_scale, prior_scale)
    for b in range(nb):
        zc[b] = math.exp(zc[b])
    if epsilon != 0:
        _mix_epsilon(zc, ok, epsilon)
    return _draw(zc, u)


@njit(cache=True)
def select(coord, sel, stochastic, rows, ctx, draws):
    """``LayeredQAgent._select``: the behaviour and the action of every robot, with libm's ``exp``.

    Records (as plain tuples, :mod:`swarmpqa._records`): ``coord`` a :class:`Coordination`, ``sel`` a
    :class:`Selection`, ``rows`` :class:`TableRows`, ``ctx`` the rows' ``swarmpqa.learning.batch.Context``,
    ``draws`` :class:`Draws`.

    Row ``i`` reads behaviour ``j``'s Q row ``base[i] + states[i, j]`` and prior row ``states[i, j + B + 1]``,
    the coordinator's row ``tables[i] * n_states + states[i, B]``; it draws from the generators
    ``gens_c[group[i]]`` (coordinator, when sampled) and ``gens_b[group[i]]`` (behaviours: the training
    draw, or the greedy ties), all the coordinator's uniforms first. A group is one learner: its rows draw
    what that learner alone would draw, and the batch-wide parts of the draw (the epsilon mix and the floor
    apply to all rows of a batch when any row needs them, as ``strategies.weights``) are taken per group.
    """
    q_rows, n_rows, cq_rows, cn_rows = rows
    tables, base, states, allowed, applicable = ctx
    gens_c, gens_b, group = draws
    q_scale, prior_scale, epsilon, floor, uses_prior, fade, priors, prior_tie, experienced = sel
    mode = _mode(coord)
    n = tables.shape[0]
    nb = allowed.shape[1]
    na = allowed.shape[2]
    u_c = _row_uniforms(gens_c, group) if mode == SAMPLED else np.empty(n)
    u_b = _row_uniforms(gens_b, group)
    behaviour = np.empty(n, np.int64)
    for i in range(n):
        behaviour[i] = _choose_behaviour(coord, i, states[i, nb], applicable, cq_rows, cn_rows, tables[i], u_c[i])
    actions = np.empty(n, np.int64)
    if not stochastic:
        for i in range(n):
            c = behaviour[i]
            r = base[i] + states[i, c]
            actions[i] = _greedy(q_rows[r], allowed[i, c], n_rows[r], experienced, priors[states[i, c + nb + 1]],
                                 prior_tie[c], u_b[i])
        return behaviour, actions
    n_groups = gens_b.shape[0]
    any_eps = np.zeros(n_groups, np.bool_)
    any_floor = np.zeros(n_groups, np.bool_)
    for i in range(n):
        any_eps[group[i]] |= epsilon[behaviour[i]] != 0
        any_floor[group[i]] |= floor[behaviour[i]] != 0
    z = np.empty(na)
    for i in range(n):
        c = behaviour[i]
        r = base[i] + states[i, c]
        faded = _fade(n_rows[r], fade) if uses_prior else 1.0
        _behaviour_row(z, q_rows[r], q_scale[c], uses_prior, priors[states[i, c + nb + 1]], prior_scale[c], faded,
                       allowed[i, c])
        for a in range(na):
            z[a] = math.exp(z[a])
        if any_eps[group[i]]:
            _mix_epsilon(z, allowed[i, c], epsilon[c])
        if any_floor[group[i]]:
            _floor(z, allowed[i, c], floor[c])
        actions[i] = _draw(z, u_b[i])
    return behaviour, actions


@njit(cache=True)
def exp_all(z):
    """libm's ``exp`` of every value (the probe that compares it with numpy's ``exp``)."""
    out = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        out[i] = math.exp(z[i])
    return out


# behaviour-update modes of ``update``
NONE, EVERY, ACTIVE = 0, 1, 2


class Transition(NamedTuple):
    """One step of every row, as :func:`update` learns from it (the contexts before and after the step)."""

    base: np.ndarray  # (m,) first Q row of each row's table
    states: np.ndarray  # (m, 2B + 1) behaviour states, coordinator state, prior rows
    next_base: np.ndarray
    next_states: np.ndarray
    actions: np.ndarray  # (m,) the actions taken
    terms: np.ndarray  # (m, T) the reward terms
    terminal: np.ndarray  # (m,) bool: no bootstrap
    next_allowed: np.ndarray  # (m, B, A) C-contiguous: the actions each behaviour may take next
    tables: np.ndarray  # (m,) the coordinator table of each row
    behaviour: np.ndarray  # (m,) the behaviour that drove
    next_applicable: np.ndarray  # (m, B) C-contiguous: the behaviours the coordinator may pick next


class BehaviourUpdate(NamedTuple):
    """Which behaviour columns learn: ``mode`` ``EVERY`` (all), ``ACTIVE`` (``cols[i]`` of row ``i``) or
    ``NONE``; ``term_cols[j]`` is the reward term behaviour ``j`` learns from."""

    mode: int
    cols: np.ndarray  # (m,) int64 (``ACTIVE`` only)
    term_cols: np.ndarray  # (B,) int64


class CoordinatorUpdate(NamedTuple):
    """Whether and from what the coordinator learns: its state column, and its rewards -- ``given`` or,
    when ``term >= 0``, ``weight * terms[:, term]`` (one product, exact whatever order a dot product would
    sum the zeros in)."""

    learns: bool
    col: int  # the coordinator state's column of ``states``
    given: np.ndarray  # (m,) rewards (used when ``term < 0``)
    term: int
    weight: float
    lr: float  # the coordinator table's rate (``<= 0`` the visit-count rate)


@njit(cache=True)
def update(table, coord_table, step, behaviours, coordinator, lr, unique):
    """One step's Q updates (``LayeredQAgent._update``): the behaviours' -- every behaviour column of every
    robot (``EVERY``, transitions robot-major), the column ``cols[i]`` of robot ``i`` (``ACTIVE``) or none
    -- then, when the coordinator learns, the coordinator's; each through :func:`q_update` with the
    bootstrap max over the next step's allowed actions and applicable behaviours.

    Records (plain tuples, :mod:`swarmpqa._records`): ``table`` and ``coord_table`` :class:`Table` (the
    behaviours' and the coordinator's), ``step`` a :class:`Transition`, ``behaviours`` a
    :class:`BehaviourUpdate`, ``coordinator`` a :class:`CoordinatorUpdate`; ``lr`` the behaviours' rate (the
    coordinator's is its record's): ``<= 0`` the visit-count rate, else the constant rate, on per-robot
    (``unique``) and shared tables alike.
    """
    q_flat, n_flat, n_actions, n_states, gamma = table
    (base, states, next_base, next_states, actions, terms, terminal, next_allowed, tables, behaviour,
     next_applicable) = step
    mode, cols, term_cols = behaviours
    learns, col, given, term, weight, lr_ = coordinator  # lr_: the coordinator table's rate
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
            flat[t] = (base[i] + states[i, j]) * n_actions + actions[i]
            next_rows[t] = next_base[i] + next_states[i, j]
            rewards[t] = terms[i, term_cols[j]]
            valid_idx[t] = i * nb + j
        q_update(table, flat, next_rows, rewards, terminal, group, next_allowed.reshape(n * nb, n_actions),
                 valid_idx, lr, unique)
    if learns:
        n_behaviours, n_states_c = table_shape(coord_table)
        flat = np.empty(n, np.int64)
        next_rows = np.empty(n, np.int64)
        valid_idx = np.empty(n, np.int64)
        for i in range(n):
            row = tables[i] * n_states_c
            flat[i] = (row + states[i, col]) * n_behaviours + behaviour[i]
            next_rows[i] = row + next_states[i, col]
            valid_idx[i] = i
        rewards = given
        if term >= 0:
            rewards = np.empty(n)
            for i in range(n):
                rewards[i] = terms[i, term] * weight
        q_update(coord_table, flat, next_rows, rewards, terminal, 1, next_applicable, valid_idx, lr_, unique)
