"""The layered learner's step: a handful of compiled kernel calls (:class:`CompiledStep`).

The kernels of :mod:`swarmpqa.learning._context_kernels` and :mod:`swarmpqa.learning._select_kernels` *are*
the learner's step -- :class:`~swarmpqa.learning.agent.LayeredQAgent` and
:class:`~swarmpqa.learning.batch.LearnerBatch` run nothing else:

* context: observation rows -> states, allowed actions, applicable behaviours in three kernel calls (the
  static repulsion rounded as a BLAS product ``w @ away`` rounds it);
* selection: one kernel call (the coordinator's choice, two-phase pre-training's sub-task rule, the
  behaviours' draw with the fading prior, or the greedy choice);
* update of the behaviours and the coordinator: one kernel call, each table at its own learning rate.

The same step written component by component in numpy -- features, state encoder, action rules,
coordinator, behaviour layer, Q-tables, each through its own numpy methods -- lives in the tests
(``tests/_numpy_learner.py``) as the oracle the kernels are checked against, step by step and table by
table (``tests/test_learning_compiled.py``). Both take libm's ``exp`` and ``atan2`` (the oracle through
:mod:`swarmpqa.libm`, not numpy's own AVX-512 loops), so they agree bit for bit wherever numba does not
vectorise with SVML; the kernels' numbers are the learner's on every machine.

The kernels take named records as plain tuples (:mod:`swarmpqa._records`): the feature extractor's
``FeatureParams``; the ``ContextParams``, assembled from the part each component hands over through a
public method (``FeatureExtractor.context_params``, ``StateEncoder.kernel_groups``,
``ActionRules.kernel_params`` with the shield's, ``FixedPriorityCoordinator.kernel_params``); each Q table's
``Table`` (``QTable.record``); and the ``Coordination`` and ``Selection`` (``BehaviourLayer.selection``) of
the learner's current mode. No component's private state is read here.

Every kernel call may serve many learners at once (:mod:`swarmpqa.learning.batch`): each row carries its
learner's tables (``base``, ``tables``) and generators (``group``), so a batch of learners steps with the
numbers each would have alone. Every update rule runs in the kernels, a constant learning rate on a shared
table too (``QTable.apply``'s batch formula for entries several robots hit in one step).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmpqa.learning import _context_kernels as _ck
from swarmpqa.learning import _kernels as _k
from swarmpqa.learning import _select_kernels as _sel
from swarmpqa.learning.features import not_finite

_NO_INT = np.zeros(0, np.int64)
_NO_FLOAT = np.zeros(0)
_NO_ROWS = np.zeros((0, 1))
_NO_COUNTS = np.zeros((0, 1), np.int32)
_NO_REF = np.zeros((0, 0))
_NO_FLAT_COUNTS = np.zeros(0, np.int32)
_NO_GEN = np.zeros((0, 2), np.intp)
_NO_TABLE = tuple(_k.Table(q_flat=_NO_FLOAT, n_flat=_NO_FLAT_COUNTS, n_actions=1, n_states=1, gamma=0.0))
_ZEROS: dict[int, np.ndarray] = {}


_ONE = np.ones(1, bool)
_BOOLS: dict[int, np.ndarray] = {}


def _zeros_bool(n: int) -> np.ndarray:
    got = _BOOLS.get(n)
    if got is None:
        got = _BOOLS[n] = np.zeros(n, bool)
        got.flags.writeable = False
    return got


def _zeros(n: int) -> np.ndarray:
    got = _ZEROS.get(n)
    if got is None:
        got = _ZEROS[n] = np.zeros(n, np.int64)
        got.flags.writeable = False
    return got


def generator_handle(rng: np.random.Generator) -> np.ndarray:
    """``(next_double address, state address)`` of ``rng``'s bit generator: what the kernels draw uniforms
    with (``Generator.random`` calls the same function on the same state). Valid while ``rng`` lives."""
    c = rng.bit_generator.ctypes
    return np.array([ctypes.cast(c.next_double, ctypes.c_void_p).value, c.state_address], np.intp)


@dataclass(slots=True)
class StepContext:
    """What a step's observation rows turned into (:meth:`CompiledStep.context`): rows follow ``names``
    (the robots' names for the dict methods, the row numbers for the array methods)."""

    names: Any
    tables: np.ndarray  # (n,) table of each robot
    base: np.ndarray  # (n,) first row of that table in the flat (T*S, A) view
    states: np.ndarray  # (n, 2B + 1): behaviour states (offsets included), coordinator state, prior rows
    allowed: np.ndarray  # (n, B, A) the actions each behaviour may choose
    applicable: np.ndarray  # (n, B) the behaviours the coordinator may pick

    def subset(self, keep: np.ndarray) -> StepContext:
        pick = np.flatnonzero(keep)
        return StepContext([self.names[i] for i in pick], self.tables[keep], self.base[keep], self.states[keep],
                           self.allowed[keep], self.applicable[keep])


class CompiledStep:
    """The constants of one learner's compiled step, built once from its components (``agent``, a
    :class:`~swarmpqa.learning.agent.LayeredQAgent`); the methods read the learner's state (tables,
    generators, training flag) at each call, so seeding, loading and copying the learner need no rebuild."""

    def __init__(self, agent: Any) -> None:
        if not agent.encoder.integer_valued:
            raise ValueError("the state encoder's term weights and biases must be integers (a state is a table "
                             "row, summed in integers by the context kernel)")
        ex, coordinator = agent.extractor, agent.coordinator
        nb = len(agent.behaviours)
        self._away = ex.away
        self._features = ex.kernel_params
        self._nb = nb
        self._order = coordinator.order
        # each component hands over its part of the context kernel's constants
        kinds = {"static": _ck.STATIC, "dynamic": _ck.DYNAMIC, "goal": _ck.GOAL}
        self._context = tuple(_ck.ContextParams(
            **ex.context_params(), **agent.encoder.kernel_groups(), **agent.rules.kernel_params(),
            **coordinator.kernel_params(), coord_col=nb, n_behaviours=nb, n_actions=len(agent.geometry.turn_angles),
            kinds_at=np.ascontiguousarray([kinds[b] for b in agent.behaviours], np.int64)))
        weights = [(t, w) for t, w in agent.config.coordinator_reward if w != 0]
        from swarmpqa.learning.behaviours import TERMS

        # a single weighted term is one product: the kernel forms it (several go through numpy's dot)
        self.coord_term = (TERMS.index(weights[0][0]), float(weights[0][1])) if len(weights) == 1 else (-1, 0.0)
        self._gens: dict[int, tuple[Any, np.ndarray]] = {}
        self._subtasks: dict[str, tuple[np.ndarray, int]] = {}

    def __getstate__(self) -> dict:  # copies and pickles drop the generator addresses (they are per object)
        state = dict(self.__dict__)
        state["_gens"] = {}
        return state

    def _gen(self, rng: np.random.Generator) -> np.ndarray:
        """:func:`generator_handle` of ``rng`` as a ``(1, 2)`` table, kept while ``rng`` lives in this step's
        learner."""
        got = self._gens.get(id(rng))
        if got is None or got[0] is not rng:
            got = self._gens[id(rng)] = (rng, generator_handle(rng)[None])
        return got[1]

    # ------------------------------------------------------------------ per step
    def prepare(self, x: np.ndarray, robots: np.ndarray, n_names: int, distinct: bool,
                ref: np.ndarray = _NO_REF, ref_robots: np.ndarray = _NO_INT) -> tuple:
        """``_context_kernels.prepare`` of the rows ``x``: ``(rows, w, values, yx, flags)``."""
        return _ck.prepare(x, ref, robots, ref_robots, n_names, distinct, self._features)

    def context(self, x: np.ndarray, names: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(states, allowed, applicable)`` of the stacked observations ``x`` of robots ``names``
        (``LayeredQAgent._context``); NaN or inf raise ``stack_observations``' ``ValueError``."""
        x64, w, values, yx, flags = _ck.prepare(x, _NO_REF, _zeros(len(x)), _NO_INT, 1, False, self._features)
        if flags & _ck.NOT_FINITE:
            raise not_finite(x, list(names) if names is not None else list(range(len(x))))
        return self.context_from(x64, w, values, yx)

    def context_from(self, x: np.ndarray, w: np.ndarray, values: np.ndarray, yx: np.ndarray,
                     segments: np.ndarray | None = None) -> tuple:
        """:meth:`context` from :meth:`prepare`'s output. ``segments`` (row bounds, ascending from 0 to
        ``len(x)``) splits the rows into the batches the numpy formulation forms the static repulsion
        ``F = w @ away`` over (one learner's rows; default: all rows): its rounding depends on whether a
        batch has one row or more (:func:`~swarmpqa.learning._context_kernels.static_repulsion`)."""
        n = len(w)
        if segments is None:
            alone = _ONE if n == 1 else _zeros_bool(n)
        else:
            alone = np.zeros(n, bool)
            sizes = np.diff(segments)
            alone[segments[:-1][sizes == 1]] = True
        f = _ck.static_repulsion(w, self._away, alone, np.empty((n, 2)))
        return _ck.context_fused(x, values, yx, f, self._context)

    def context_rows(self, x: np.ndarray, robots: np.ndarray, n_names: int, alone: np.ndarray) -> tuple:
        """``(states, allowed, applicable, flags)`` of rows ``x`` in one kernel call (no reference rows, no
        check of repeated robots); ``alone`` marks the rows formed as a one-row product (see
        :meth:`context_from`)."""
        return _ck.context_rows(x, robots, n_names, alone, self._features, self._away, self._context)

    def coordination(self, agent: Any) -> _sel.Coordination:
        """The coordinator's record for the kernels, as the learner stands (training flag, sub-task)."""
        coord, cfg = agent.coordinator, agent.config
        goal = agent.behaviours.index("goal") if "goal" in agent.behaviours else -1
        if agent.subtask is not None:
            table, fallback = self._subtask_table(agent)
            return tuple(_sel.Coordination(_sel.SUBTASK, 0.0, 0.0, 0.0, table, self._order, _NO_ROWS, 0, goal,
                                           fallback))
        if not coord.learns:
            return tuple(_sel.Coordination(_sel.FIXED, 0.0, 0.0, 0.0, coord.choice_table, self._order, _NO_ROWS, 0,
                                           goal, -1))
        mode, eps, q_scale, prior_scale = _sel.GREEDY, 0.0, 0.0, 0.0
        if agent.training or cfg.evaluation == "stochastic":
            s = coord.strategy
            mode, eps, q_scale, prior_scale = _sel.SAMPLED, float(s.epsilon), float(s.q_scale), float(s.prior_scale)
        return tuple(_sel.Coordination(mode, eps, q_scale, prior_scale, coord.choice_table, self._order,
                                       coord.prior_table, coord.qtable.n_states, goal, -1))

    def _subtask_table(self, agent: Any) -> tuple[np.ndarray, int]:
        """Two-phase pre-training's choice per coordinator state and its fallback (``LayeredQAgent``'s rule)."""
        key = agent.subtask
        got = self._subtasks.get(key)
        if got is None:
            goal = agent.behaviours.index("goal")
            coord = agent.coordinator
            n = agent.coord_discretiser.n_states
            if key == "goal":
                got = (np.full(n, goal, np.int64), -1)
            else:
                levels = agent.coord_discretiser.state_levels()
                table = coord.choose_from_levels(*levels, allowed=frozenset((key, "goal")))
                got = (np.ascontiguousarray(table, np.int64), agent.behaviours.index(key))
            self._subtasks[key] = got
        return got

    def selection(self, agent: Any) -> _sel.Selection:
        """The behaviour layer's record for the kernels, as the learner stands (training or evaluation)."""
        return agent.layer.selection(agent.training)

    def generators(self, agent: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(coordinator, behaviours)`` generator handles ``(1, 2)`` of ``agent`` for its current mode."""
        coord, layer = agent.coordinator, agent.layer
        stochastic = agent.training or agent.config.evaluation == "stochastic"
        gen_b = self._gen(layer.train_rng if agent.training else layer.eval_rng)
        gen_c = _NO_GEN
        if coord.learns and agent.subtask is None and stochastic:
            gen_c = self._gen(coord.strategy.rng if agent.training else coord.eval_rng)
        return gen_c, gen_b

    def select(self, agent: Any, ctx: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(behaviour, actions)`` of ``LayeredQAgent._select`` in one kernel call."""
        coord, q = agent.coordinator, agent.layer.qtable
        cq_rows, cn_rows = (coord.qtable.q_rows, coord.qtable.n_rows) if coord.learns else (_NO_ROWS, _NO_COUNTS)
        gen_c, gen_b = self.generators(agent)
        stochastic = agent.training or agent.config.evaluation == "stochastic"
        return _sel.select(self.coordination(agent), self.selection(agent), stochastic,
                           (q.q_rows, q.n_rows, cq_rows, cn_rows),  # TableRows
                           (ctx.tables, ctx.base, ctx.states, ctx.allowed, ctx.applicable),  # batch.Context
                           (gen_c, gen_b, _zeros(len(ctx.tables))))  # Draws

    def update(self, agent: Any, ctx: Any, behaviour: np.ndarray, acts: np.ndarray, terms: np.ndarray,
               nxt: Any, terminal: np.ndarray, tables: tuple | None = None, rewards: np.ndarray | None = None
               ) -> None:
        """``LayeredQAgent._update`` in one kernel call. ``tables`` (the behaviours' and the coordinator's
        ``Table`` records) and ``rewards`` (the coordinator's, where its reward weighs several terms) default
        to the agent's own tables and one product over all rows; a :class:`~swarmpqa.learning.batch.LearnerBatch`
        passes its shared tables and one product per learner."""
        coord = agent.coordinator
        learns = coord.learns and agent.subtask is None
        cols = agent.learning_columns(behaviour)
        mode = _sel.EVERY if cols is None else (_sel.ACTIVE if len(cols) else _sel.NONE)
        term, weight = self.coord_term
        if tables is None:
            tables = (agent.qtable.record(), coord.qtable.record() if learns else _NO_TABLE)
        if not learns or term >= 0:
            rewards = _NO_FLOAT
        elif rewards is None:
            rewards = terms.dot(agent.coordinator_weights)  # BLAS, as the oracle sums the weighted terms
        # per-step records as plain tuples in field order (built by keyword they cost ~1 us each a step)
        step = (ctx.base, ctx.states, nxt.base, nxt.states, acts, terms, terminal,  # Transition
                np.ascontiguousarray(nxt.allowed), ctx.tables, behaviour, np.ascontiguousarray(nxt.applicable))
        learn_cols = (mode, _NO_INT if cols is None else np.asarray(cols, np.int64), agent.layer.term_columns)
        coord_lr = rate(coord.qtable.learning_rate) if learns else 0.0
        _sel.update(tables[0], tables[1], step, learn_cols,  # BehaviourUpdate
                    (learns, self._nb, rewards, term, float(weight), coord_lr),  # CoordinatorUpdate
                    rate(agent.qtable.learning_rate), not agent.config.shared_table)


def rate(learning_rate: float | None) -> float:
    """A table's learning rate as the update kernel takes it: ``0.0`` for the visit-count schedule."""
    return 0.0 if learning_rate is None else float(learning_rate)
