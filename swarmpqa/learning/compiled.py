"""The layered learner's step as a handful of compiled kernel calls (:class:`CompiledStep`).

:class:`~swarmpqa.learning.agent.LayeredQAgent` wires its components -- features, state encoder, action
rules, coordinator, behaviour layer, Q-tables -- with small numpy operations, one component at a time;
that formulation is the readable definition and stays in place. This module runs the same step through
the kernels of :mod:`swarmpqa.learning._step_kernels`: one observation batch becomes states, allowed
actions and applicable behaviours in three kernel calls around numpy's ``matmul`` and ``arctan2``; the
selection is two or three kernel calls around numpy's ``exp``; the update of the behaviours and the
coordinator is one call. The numbers are those of the numpy formulation, bit for bit (the kernels
repeat its floating-point operations in order; random numbers are drawn by the same generators in the
same order), which ``tests/test_learning_compiled.py`` checks step by step against it.

What it does not cover falls back to the numpy formulation (``select`` and ``update`` return ``None``):
the two-phase pre-training's sub-task rule, strategies whose generators differ between behaviours, and
a constant learning rate on a shared table (the batch formula of ``QTable.batch_update``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmpqa.learning import _kernels as _k
from swarmpqa.learning import _step_kernels as _sk

_NO_INT = np.zeros(0, np.int64)
_NO_FLOAT = np.zeros(0)
_NO_ROWS = np.zeros((0, 1))
_NO_COUNTS = np.zeros((0, 1), np.int32)
_NO_TABLE = np.zeros((0, 1))
_NO_MASK = np.zeros((0, 1), bool)
_NO_FLAT = np.zeros(0)
_NO_FLAT_COUNTS = np.zeros(0, np.int32)


class CompiledStep:
    """The constants of one learner's compiled step, built once from its components (``agent``, a
    :class:`~swarmpqa.learning.agent.LayeredQAgent`); the methods read the learner's state (tables,
    generators, training flag) at each call, so seeding, loading and copying the learner need no rebuild."""

    def __init__(self, agent: Any) -> None:
        ex, enc, rules, g = agent.extractor, agent.encoder, agent.rules, agent.geometry
        cols = ex.columns
        lay = g.layout
        sl = lay.slices
        nb = len(agent.behaviours)
        self._static = (sl["ranges"].start, sl["hit_kind"].start, lay.n_rays, g.max_range, g.d_min, ex._inv_range)
        self._away = ex._away
        self._feature_args = (ex._kernel_ints, ex._kernel_floats)
        self._nb = nb
        coordinator = agent.coordinator
        self._order = np.array(coordinator._order, np.int64)
        self._context_args = self._pack_context(agent, ex, enc, rules, g, cols, lay, sl, nb, coordinator)

    @classmethod
    def build(cls, agent: Any) -> CompiledStep | None:
        """The compiled step of ``agent``, or ``None`` where its state encoder is not integer-valued (the
        compiled encoder sums in integers)."""
        enc = agent.encoder
        weights = np.concatenate([enc._term_weight, enc._bias])
        if not (np.all(weights == np.round(weights)) and np.all(np.abs(weights) < 2.0**52)):
            return None
        return cls(agent)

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
                     "kinds_at": [{"static": _sk.STATIC, "dynamic": _sk.DYNAMIC, "goal": _sk.GOAL}[b]
                                  for b in agent.behaviours],
                     "gout0": [k for k, _, _ in keys], "gcol0": [c for _, c, _ in keys],
                     "gweight0": [w for _, _, w in keys],
                     "gstart0": np.cumsum([0] + [len(groups[key]) for key in keys]), "bias0": np.round(enc._bias)}
        at = len(_sk.CONTEXT_INTS)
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
        header = [ints[k] if k in ints else offsets[k] for k in _sk.CONTEXT_INTS]
        ci = np.concatenate([np.array(header, np.int64)] + [np.asarray(v, np.int64) for v in int_parts.values()])
        cf = np.concatenate([np.array(floats, np.float64)] + [np.asarray(v, np.float64) for v in float_parts.values()])
        cb = np.concatenate([np.asarray(v, bool) for v in bool_parts.values()])
        return ci, cf, cb

    # ------------------------------------------------------------------ per step
    def context(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(states, allowed, applicable)`` of the stacked observations ``x`` (``LayeredQAgent._context``)."""
        w = _k.static_weights(x, *self._static)
        f = w @ self._away  # BLAS: its summation order decides the sign of an exactly symmetric F
        values, ys, xs, _ = _k.features(x, f, *self._feature_args)
        angles = np.arctan2(ys, xs, out=ys)
        return _sk.context(x, values, angles, *self._context_args)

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
        n = len(ctx.tables)
        states, applicable = ctx.states, ctx.applicable
        p, u_c, eps_c = _NO_ROWS, _NO_FLOAT, 0.0
        cq_rows, cn_rows, n_states_c, prior_table = _NO_ROWS, _NO_COUNTS, 0, _NO_TABLE
        if not coord.learns:
            mode = _sk.FIXED
        else:
            cq = coord.qtable
            cq_rows, cn_rows, n_states_c, prior_table = cq.q_rows, cq.n_rows, cq.n_states, coord.prior_table
            if training or coord._stochastic_eval:
                mode = _sk.SAMPLED
                s = coord.strategy
                z = _sk.coordinator_logits(cq_rows, n_states_c, ctx.tables, states, self._nb, prior_table,
                                           bool(s.prior_scale), float(s.prior_scale), float(s.q_scale), applicable)
                p = np.exp(z, out=z)
                u_c = (s.rng if training else coord.eval_rng).random(n)
                eps_c = float(s.epsilon)
            else:
                mode = _sk.GREEDY
        q = layer.qtable
        if stochastic:
            u_b = _NO_FLOAT
            prior_tie = np.zeros(self._nb, bool)
        else:
            u_b = layer.eval_rng.random(n)
            prior_tie = layer._uses_prior & (cfg.greedy_fallback == "prior")
        behaviour, z, actions = _sk.choose(
            mode, p, u_c, eps_c, applicable, coord.choice_table, self._order, cq_rows, cn_rows, n_states_c,
            ctx.tables, states, self._nb, prior_table, stochastic, q.q_rows, q.n_rows, ctx.base, ctx.allowed,
            selector._qs, selector._ps, selector.uses_prior, layer._prior_rows, u_b,
            cfg.greedy_scope == "experienced", prior_tie)
        if stochastic:
            p = np.exp(z, out=z)
            u_b = selector._rngs[0].random(n)
            actions = _sk.sample_actions(p, behaviour, ctx.allowed, selector._eps, selector._floor, u_b)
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
        mode = _sk.EVERY if cols is None else (_sk.ACTIVE if len(cols) else _sk.NONE)
        if learns:
            cq = coord.qtable
            cqf, cnf, c_actions, c_states, c_gamma = cq._q_flat, cq._n_flat, cq.n_actions, cq.n_states, cq.gamma
            if cq.learning_rate != lr:
                return False
            rewards = terms.dot(agent._coord_w)  # BLAS, as the numpy formulation sums the weighted terms
        else:
            cqf, cnf, c_actions, c_states, c_gamma, rewards = _NO_FLAT, _NO_FLAT_COUNTS, 1, 1, 0.0, _NO_FLOAT
        _sk.update(q._q_flat, q._n_flat, q.n_actions, q.gamma, 0.0 if lr is None else float(lr), unique, mode,
                   _NO_INT if cols is None else np.asarray(cols, np.int64), ctx.base, ctx.states, nxt.base,
                   nxt.states, acts, terms, agent.layer.term_columns, terminal, np.ascontiguousarray(nxt.allowed),
                   learns, cqf, cnf, c_actions, c_states, ctx.tables, self._nb, behaviour, rewards,
                   np.ascontiguousarray(nxt.applicable), c_gamma)
        return True
