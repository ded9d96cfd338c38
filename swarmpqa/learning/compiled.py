"""The layered learner's step as a handful of compiled kernel calls (:class:`CompiledStep`).

:class:`~swarmpqa.learning.agent.LayeredQAgent` wires its components -- features, state encoder, action
rules, coordinator, behaviour layer, Q-tables -- with small numpy operations, one component at a time;
that formulation is the readable definition and stays in place. This module runs the same step through
the kernels of :mod:`swarmpqa.learning._context_kernels` and :mod:`swarmpqa.learning._select_kernels`:

* context: observation rows -> states, allowed actions, applicable behaviours in two kernel calls around
  numpy's ``matmul`` (the static repulsion, whose BLAS rounding the kernels cannot repeat);
* selection: one kernel call;
* update of the behaviours and the coordinator: one kernel call.

The numbers are those of the numpy formulation, bit for bit: the kernels repeat its floating-point
operations in order, and draw the uniforms from the learner's generators in the same order (through the
bit generator's C interface). ``tests/test_learning_compiled.py`` checks it step by step.

Where numpy's ``exp`` or ``arctan2`` is not libm's (numpy has its own SIMD versions on AVX-512 machines;
numba may use Intel's SVML), the kernels cannot take them: :func:`libm_matches_numpy` compares both on a
fixed probe once per process, and where they differ the step runs in more calls around numpy's ``exp``
and ``arctan2`` instead (``CompiledStep.fused`` False), with the same numbers.

What it does not cover falls back to the numpy formulation (``select`` and ``update`` return ``None`` or
``False``): the two-phase pre-training's sub-task rule, strategies whose generators differ between
behaviours, the training draw of a prior that fades with visits (``prior_fade``), and a constant learning
rate on a shared table (the batch formula of ``QTable.batch_update``).
"""

from __future__ import annotations

import ctypes
import functools
from typing import Any

import numpy as np

from swarmpqa.learning import _context_kernels as _ck
from swarmpqa.learning import _select_kernels as _sel
from swarmpqa.learning.features import not_finite

_NO_INT = np.zeros(0, np.int64)
_NO_FLOAT = np.zeros(0)
_NO_ROWS = np.zeros((0, 1))
_NO_COUNTS = np.zeros((0, 1), np.int32)
_NO_REF = np.zeros((0, 0))
_NO_FLAT_COUNTS = np.zeros(0, np.int32)
_NO_GEN = np.zeros(2, np.intp)
_ZEROS: dict[int, np.ndarray] = {}
FUSED_MAX_ROWS = 16  # up to this batch, the split training selection takes one exp over every behaviour


def _zeros(n: int) -> np.ndarray:
    got = _ZEROS.get(n)
    if got is None:
        got = _ZEROS[n] = np.zeros(n, np.int64)
        got.flags.writeable = False
    return got


@functools.cache
def libm_matches_numpy() -> bool:
    """Whether numpy's ``exp`` and ``arctan2`` give libm's results, as the kernels compute them, on a fixed
    probe of 30,000 values (signed zeros, infinities, the ranges the learner meets); False on machines where
    numpy dispatches its own AVX-512 loops, and where numba would vectorise with SVML."""
    import numba

    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as features
    if numba.config.USING_SVML or any(features.get(f) for f in ("AVX512F", "AVX512_SKX")):
        return False
    rng = np.random.default_rng(20261216)
    special = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, 5e-324, -5e-324, 1e-300, 1e300])
    z = np.concatenate([-rng.exponential(3.0, 10_000), -rng.exponential(300.0, 2_000), -special[:8] ** 2])
    ang = rng.uniform(-np.pi, np.pi, 8_000)
    y = np.concatenate([rng.normal(size=6_000), np.sin(ang), rng.choice(special, 2_000)])
    x = np.concatenate([rng.normal(size=6_000), np.cos(ang), rng.choice(special, 2_000)])
    same = np.array_equal(np.exp(z).view(np.int64), _sel.exp_all(z).view(np.int64))
    return bool(same and np.array_equal(np.arctan2(y, x).view(np.int64), _ck.atan2_all(y, x).view(np.int64)))


def generator_handle(rng: np.random.Generator) -> np.ndarray:
    """``(next_double address, state address)`` of ``rng``'s bit generator: what the kernels draw uniforms
    with (``Generator.random`` calls the same function on the same state). Valid while ``rng`` lives."""
    c = rng.bit_generator.ctypes
    return np.array([ctypes.cast(c.next_double, ctypes.c_void_p).value, c.state_address], np.intp)


class CompiledStep:
    """The constants of one learner's compiled step, built once from its components (``agent``, a
    :class:`~swarmpqa.learning.agent.LayeredQAgent`); the methods read the learner's state (tables,
    generators, training flag) at each call, so seeding, loading and copying the learner need no rebuild."""

    def __init__(self, agent: Any, fused: bool | None = None) -> None:
        ex, enc, rules, g = agent.extractor, agent.encoder, agent.rules, agent.geometry
        cols = ex.columns
        lay = g.layout
        sl = lay.slices
        nb = len(agent.behaviours)
        self.fused = libm_matches_numpy() if fused is None else bool(fused)
        self._away = ex._away
        self._prepare_args = (ex._kernel_ints, np.append(ex._kernel_floats, ex._inv_range))
        self._nb = nb
        coordinator = agent.coordinator
        self._order = np.array(coordinator._order, np.int64)
        self._context_args = self._pack_context(agent, ex, enc, rules, g, cols, lay, sl, nb, coordinator)
        weights = [(t, w) for t, w in agent.config.coordinator_reward if w != 0]
        from swarmpqa.learning.behaviours import TERMS

        # a single weighted term is one product: the kernel forms it (several go through numpy's dot)
        self._coord_term = (TERMS.index(weights[0][0]), float(weights[0][1])) if len(weights) == 1 else (-1, 0.0)
        self._gens: dict[int, tuple[Any, np.ndarray]] = {}

    @classmethod
    def build(cls, agent: Any, fused: bool | None = None) -> CompiledStep | None:
        """The compiled step of ``agent``, or ``None`` where its state encoder is not integer-valued (the
        compiled encoder sums in integers). ``fused`` forces the kernels' own ``exp`` / ``atan2`` (True; only
        right where :func:`libm_matches_numpy`) or numpy's (False); default: :func:`libm_matches_numpy`."""
        enc = agent.encoder
        weights = np.concatenate([enc._term_weight, enc._bias])
        if not (np.all(weights == np.round(weights)) and np.all(np.abs(weights) < 2.0**52)):
            return None
        return cls(agent, fused)

    def __getstate__(self) -> dict:  # copies and pickles drop the generator addresses (they are per object)
        state = dict(self.__dict__)
        state["_gens"] = {}
        return state

    def _gen(self, rng: np.random.Generator) -> np.ndarray:
        """:func:`generator_handle` of ``rng``, kept while ``rng`` lives in this step's learner."""
        got = self._gens.get(id(rng))
        if got is None or got[0] is not rng:
            got = self._gens[id(rng)] = (rng, generator_handle(rng))
        return got[1]

    @staticmethod
    def _pack_context(agent, ex, enc, rules, g, cols, lay, sl, nb, coordinator):
        """``(ci, cf, cb)``: the constants of ``_step_kernels.context``, packed (see ``CONTEXT_INTS``)."""
        shield = rules.shield
        turns = np.asarray(g.turn_angles, dtype=float)
        ray = np.asarray(g.ray_angles, dtype=float)
        if shield is not None:
            ray_cos, ray_sin, px, py = shield._cos, shield._sin, shield._px, shield._py
        else:
            ray_cos, ray_sin = np.cos(ray), np.sin(ray)
            px, py = g.step_length * np.cos(turns), g.step_length * np.sin(turns)
        # terms on one column with one weight, for one output, form a group: sorted thresholds
        groups: dict[tuple[int, int, int], list[float]] = {}
        for k, c, t, w in zip(enc._term_col.tolist(), enc._cols.tolist(), enc._thresholds.tolist(),
                              np.round(enc._term_weight).astype(np.int64).tolist()):
            groups.setdefault((k, c, w), []).append(t)
        keys = sorted(groups)
        thresholds = [t for key in keys for t in sorted(groups[key])]
        n_out = len(enc._bias)
        ints = {"first_turn": lay.n_rays + 3, "n_turns": 3 + ex.kd + (1 if ex.want_dynamic_prior else 0),
                "col_front": cols["front_range"], "col_cone": cols["cone_range"], "shield": int(shield is not None),
                "ranges0": sl["ranges"].start, "kinds0": sl["hit_kind"].start, "n_rays": lay.n_rays,
                "nb0": sl["neighbors"].start, "k_neighbors": lay.k_neighbors, "mask0": sl["neighbor_mask"].start,
                "any_turnaround": int(rules.any_turnaround), "col_static_turn": cols["static_turn"],
                "col_dynamic_turn": cols.get("dynamic_turn", -1), "col_nb_present0": cols.get("nb_present0", -1),
                "goal": -1 if coordinator._goal is None else coordinator._goal, "order0": coordinator._order[0],
                "coord_col": nb, "n_behaviours": nb, "n_actions": len(turns), "n_outputs": n_out,
                "n_groups": len(keys)}
        int_parts = {"front0": ex._front, "cone0": ex._cone,
                     "kinds_at": [{"static": _ck.STATIC, "dynamic": _ck.DYNAMIC, "goal": _ck.GOAL}[b]
                                  for b in agent.behaviours],
                     "gout0": [k for k, _, _ in keys], "gcol0": [c for _, c, _ in keys],
                     "gweight0": [w for _, _, w in keys],
                     "gstart0": np.cumsum([0] + [len(groups[key]) for key in keys]), "bias0": np.round(enc._bias)}
        at = len(_ck.CONTEXT_INTS)
        offsets = {}
        for name, part in int_parts.items():
            offsets[name] = at
            at += len(part)
        offsets["cone1"] = offsets["cone0"] + len(ex._cone)
        float_parts = {"cos0": ray_cos, "sin0": ray_sin, "px0": px, "py0": py, "thresholds0": thresholds}
        floats = [g.max_range, g.radius, g.neighbor_range, g.step_length, 0.0, 0.0, rules._window]
        margin = shield.margin if shield is not None else g.d_min
        floats[4], floats[5] = (g.radius + margin) ** 2, (2 * g.radius + margin) ** 2
        at = len(floats)
        for name, part in float_parts.items():
            offsets[name] = at
            at += len(part)
        bool_parts = {"forward0": rules.forward, "goal_turns0": rules.goal_turns,
                      "mask_table0": np.asarray(coordinator.mask_table, bool).ravel()}
        at = 0
        for name, part in bool_parts.items():
            offsets[name] = at
            at += len(part)
        header = [ints[k] if k in ints else offsets[k] for k in _ck.CONTEXT_INTS]
        ci = np.concatenate([np.array(header, np.int64)] + [np.asarray(v, np.int64) for v in int_parts.values()])
        cf = np.concatenate([np.array(floats, np.float64)] + [np.asarray(v, np.float64) for v in float_parts.values()])
        cb = np.concatenate([np.asarray(v, bool) for v in bool_parts.values()])
        return ci, cf, cb

    # ------------------------------------------------------------------ per step
    def prepare(self, x: np.ndarray, robots: np.ndarray, n_names: int, distinct: bool,
                ref: np.ndarray = _NO_REF, ref_robots: np.ndarray = _NO_INT) -> tuple:
        """``_context_kernels.prepare`` of the rows ``x``: ``(rows, w, values, yx, flags)``."""
        return _ck.prepare(x, ref, robots, ref_robots, n_names, distinct, *self._prepare_args)

    def context(self, x: np.ndarray, names: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(states, allowed, applicable)`` of the stacked observations ``x`` of robots ``names``
        (``LayeredQAgent._context``); NaN or inf raise ``stack_observations``' ``ValueError``."""
        x64, w, values, yx, flags = _ck.prepare(x, _NO_REF, _zeros(len(x)), _NO_INT, 1, False, *self._prepare_args)
        if flags & _ck.NOT_FINITE:
            raise not_finite(x, list(names) if names is not None else list(range(len(x))))
        return self.context_from(x64, w, values, yx)

    def context_from(self, x: np.ndarray, w: np.ndarray, values: np.ndarray, yx: np.ndarray) -> tuple:
        """:meth:`context` from :meth:`prepare`'s output."""
        f = w @ self._away  # BLAS: its summation order decides the sign of an exactly symmetric F
        if self.fused:
            return _ck.context_fused(x, values, yx, f, *self._context_args)
        np.add(f[:, ::-1].T, 0.0, out=yx[:, :, 2])  # F as the angles' column 2 (+ 0.0: -0 reads as +0)
        angles = np.arctan2(yx[0], yx[1], out=yx[0])
        return _ck.context(x, values, angles, *self._context_args)

    def select(self, agent: Any, ctx: Any) -> tuple[np.ndarray, np.ndarray] | None:
        """``(behaviour, actions)`` of ``LayeredQAgent._select``, or ``None`` where it does not apply."""
        if agent.subtask is not None:
            return None
        training = agent.training
        cfg = agent.config
        layer = agent.layer
        coord = agent.coordinator
        stochastic = training or cfg.evaluation == "stochastic"
        selector = layer._train if training else layer._frozen
        if stochastic and len(selector._rngs) != 1:
            return None
        if training and cfg.prior_fade > 0 and selector.uses_prior:
            return None  # the fading prior (visits per row) is drawn by the numpy formulation
        states, applicable = ctx.states, ctx.applicable
        gen_c, eps_c, q_scale_c, prior_scale_c = _NO_GEN, 0.0, 0.0, 0.0
        cq_rows, cn_rows, n_states_c, prior_table = _NO_ROWS, _NO_COUNTS, 0, _NO_ROWS
        if not coord.learns:
            mode = _sel.FIXED
        else:
            cq = coord.qtable
            cq_rows, cn_rows, n_states_c, prior_table = cq.q_rows, cq.n_rows, cq.n_states, coord.prior_table
            if training or coord._stochastic_eval:
                mode = _sel.SAMPLED
                s = coord.strategy
                gen_c = self._gen(s.rng if training else coord.eval_rng)
                eps_c, q_scale_c, prior_scale_c = float(s.epsilon), float(s.q_scale), float(s.prior_scale)
            else:
                mode = _sel.GREEDY
        q = layer.qtable
        gen_b = self._gen(selector._rngs[0] if stochastic else layer.eval_rng)
        prior_tie = layer._uses_prior & (cfg.greedy_fallback == "prior")
        experienced = cfg.greedy_scope == "experienced"
        if self.fused:
            return _sel.select(mode, gen_c, eps_c, q_scale_c, prior_scale_c, applicable, coord.choice_table,
                               self._order, cq_rows, cn_rows, n_states_c, ctx.tables, states, prior_table, stochastic,
                               q.q_rows, q.n_rows, ctx.base, ctx.allowed, selector._qs, selector._ps,
                               selector.uses_prior, layer._prior_rows, selector._eps, selector._floor, gen_b,
                               experienced, prior_tie)
        p = _NO_ROWS
        if mode == _sel.SAMPLED:
            if len(ctx.tables) <= FUSED_MAX_ROWS and stochastic and prior_scale_c:
                # a small batch: every behaviour's logits beside the coordinator's, one exp, one draw call
                z = _sel.all_logits(cq_rows, n_states_c, ctx.tables, states, prior_table, prior_scale_c, q_scale_c,
                                    applicable, q.q_rows, ctx.base, ctx.allowed, selector._qs, selector._ps,
                                    selector.uses_prior, layer._prior_rows)
                return _sel.choose_and_sample(np.exp(z, out=z), gen_c, eps_c, applicable, ctx.allowed, selector._eps,
                                              selector._floor, gen_b)
            z = _sel.coordinator_logits(cq_rows, n_states_c, ctx.tables, states, self._nb, prior_table,
                                        bool(prior_scale_c), prior_scale_c, q_scale_c, applicable)
            p = np.exp(z, out=z)
        behaviour, z, actions = _sel.choose(
            mode, p, gen_c, eps_c, applicable, coord.choice_table, self._order, cq_rows, cn_rows, n_states_c,
            ctx.tables, states, prior_table, stochastic, q.q_rows, q.n_rows, ctx.base, ctx.allowed,
            selector._qs, selector._ps, selector.uses_prior, layer._prior_rows, gen_b, experienced, prior_tie)
        if stochastic:
            actions = _sel.sample_actions(np.exp(z, out=z), behaviour, ctx.allowed, selector._eps, selector._floor,
                                          gen_b)
        return behaviour, actions

    def update(self, agent: Any, ctx: Any, behaviour: np.ndarray, acts: np.ndarray, terms: np.ndarray,
               nxt: Any, terminal: np.ndarray) -> bool:
        """``LayeredQAgent._update`` in one kernel call; ``False`` (nothing done) where it does not apply."""
        q = agent.qtable
        coord = agent.coordinator
        unique = not agent.config.shared_table
        lr = q.learning_rate
        learns = coord.learns and agent.subtask is None
        if lr is not None and not unique:
            return False
        cols = agent._learning_columns(behaviour)
        mode = _sel.EVERY if cols is None else (_sel.ACTIVE if len(cols) else _sel.NONE)
        term, weight = self._coord_term
        rewards = _NO_FLOAT
        if learns:
            cq = coord.qtable
            cqf, cnf, c_actions, c_states, c_gamma = cq._q_flat, cq._n_flat, cq.n_actions, cq.n_states, cq.gamma
            if cq.learning_rate != lr:
                return False
            if term < 0:
                rewards = terms.dot(agent._coord_w)  # BLAS, as the numpy formulation sums the weighted terms
        else:
            cqf, cnf, c_actions, c_states, c_gamma = _NO_FLOAT, _NO_FLAT_COUNTS, 1, 1, 0.0
        _sel.update(q._q_flat, q._n_flat, q.n_actions, q.gamma, 0.0 if lr is None else float(lr), unique, mode,
                    _NO_INT if cols is None else np.asarray(cols, np.int64), ctx.base, ctx.states, nxt.base,
                    nxt.states, acts, terms, agent.layer.term_columns, terminal, np.ascontiguousarray(nxt.allowed),
                    learns, cqf, cnf, c_actions, c_states, ctx.tables, self._nb, behaviour, rewards, term, weight,
                    np.ascontiguousarray(nxt.applicable), c_gamma)
        return True
