"""Many layered learners of one configuration stepped as one (:class:`LearnerBatch`).

A study runs the same learner on many seeds: each run is its own :class:`~swarmpqa.learning.agent.LayeredQAgent`
with its own tables and generators, flying its own world. Stepping them one by one costs a kernel dispatch
per learner and step; here every learner of the batch sits in a *slot* whose tables live in one shared
array, and one kernel call serves the rows of all of them:

* the rows of one step are robots of many learners; row ``i`` names its slot (``slots[i]``) and its robot
  in that learner (``robots[i]``);
* each row reads and updates its own learner's tables (the slot's range of the shared arrays) and draws
  from its own learner's generators (the kernels' per-row generator handles), so **every learner gets the
  numbers it would have alone**, whatever else shares the batch (``tests/test_learning_batch.py``);
* the static repulsion ``F = w @ away`` is a BLAS product whose rounding depends on the rows it is formed
  over, so it is formed per learner (``segments``: the rows of one learner are contiguous), over the
  rows the learner alone would form it over.

The learners themselves stay whole objects: :meth:`attach` moves a learner's tables into its slot (its
``QTable`` arrays become views of the shared arrays), so inspecting, copying (``frozen_copy``) or saving a
learner works as before; a copy owns its own arrays again. Training rows and evaluation rows go to
separate calls (:meth:`select` with ``training``), since the two modes select differently.

Not served here (``ValueError`` on :meth:`attach`): learners of another configuration or env than the
first -- envs that differ in what draws their maps only (:data:`swarmpqa.world_configs.MAP_FIELDS`:
obstacle density, scenario, ...) count as one, since the learner reads none of it.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from swarmpqa.learning import _select_kernels as _sel
from swarmpqa.learning.compiled import _NO_COUNTS, _NO_GEN, _NO_ROWS, _NO_TABLE, generator_handle
from swarmpqa.world_configs import step_part


class Context(NamedTuple):
    """What a batch of observation rows turned into (rows follow the caller's ``slots`` / ``robots``)."""

    tables: np.ndarray  # (m,) global table of each row (slot * tables per learner + local table)
    base: np.ndarray  # (m,) first row of that table in the shared (tables * S, A) view
    states: np.ndarray  # (m, 2B + 1) behaviour states, coordinator state, prior rows
    allowed: np.ndarray  # (m, B, A) the actions each behaviour may choose
    applicable: np.ndarray  # (m, B) the behaviours the coordinator may pick

    def take(self, rows: np.ndarray) -> Context:
        """The context of ``rows`` (indices or a bool mask)."""
        return Context(*(a[rows] for a in self))


def segments_of(slots: np.ndarray) -> np.ndarray:
    """Row bounds ``[0, ..., m]`` of the runs of equal consecutive ``slots`` (one learner's contiguous rows)."""
    m = len(slots)
    if not m:
        return np.zeros(1, np.int64)
    cut = np.flatnonzero(slots[1:] != slots[:-1]) + 1
    return np.concatenate([[0], cut, [m]]).astype(np.int64)


class LearnerBatch:
    """``capacity`` slots of layered learners sharing one configuration (see the module docstring).

    ``template`` is a learner of that configuration (its env config, robots and learner config fix the
    batch's); it is not attached.
    """

    def __init__(self, template: Any, capacity: int) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise ValueError(f"capacity must be an int >= 1, got {capacity!r}")
        self.capacity = int(capacity)
        self.config, self.env_config = template.config, template.env_config
        self._env_step = step_part(template.env_config)  # learners of worlds that differ in their maps only share
        self.n_robots = len(template.agent_names)
        self.step = template.compiled  # constants only: every learner of the configuration has the same
        q = template.qtable
        self.tables_per_slot, self.n_states, self.n_actions = q.n_tables, q.n_states, q.n_actions
        self._q = np.zeros((self.capacity * q.n_tables, q.n_states, q.n_actions))
        self._n = np.zeros(self._q.shape, np.int32)
        self.q_rows, self.n_rows = self._q.reshape(-1, q.n_actions), self._n.reshape(-1, q.n_actions)
        coord = template.coordinator
        self.coordinator_learns = coord.learns
        if coord.learns:
            cq = coord.qtable
            self.n_coord_states = cq.n_states
            self._cq = np.zeros((self.capacity * cq.n_tables, cq.n_states, cq.n_actions))
            self._cn = np.zeros(self._cq.shape, np.int32)
            self.cq_rows, self.cn_rows = self._cq.reshape(-1, cq.n_actions), self._cn.reshape(-1, cq.n_actions)
        else:
            self.n_coord_states = 0
            self.cq_rows, self.cn_rows = _NO_ROWS, _NO_COUNTS
        self.agents: list[Any] = [None] * self.capacity
        # generator handles per slot: (training behaviours, evaluation, training coordinator, evaluation coordinator)
        self._gens = np.zeros((4, self.capacity, 2), np.intp)
        self._record_cache: dict[tuple, tuple] = {}
        self._robot_table = (np.zeros(self.n_robots, np.int64) if self.config.shared_table
                             else np.arange(self.n_robots, dtype=np.int64))

    # ------------------------------------------------------------------ slots
    def attach(self, slot: int, agent: Any) -> None:
        """Put ``agent`` in ``slot``: its tables' values move into the slot's range of the shared arrays and
        its ``QTable`` arrays become views of it (whatever held the slot before is overwritten)."""
        if not 0 <= slot < self.capacity:
            raise ValueError(f"slot must lie in [0, {self.capacity}), got {slot!r}")
        if not self.serves(agent):
            raise ValueError("every learner of a LearnerBatch must have the batch's config and env config (but "
                             "for the fields that draw maps: swarmpqa.world_configs.MAP_FIELDS)")
        t = self.tables_per_slot
        lo = slot * t
        self._rehome(agent.qtable, self._q, self._n, lo, t)
        if self.coordinator_learns:
            self._rehome(agent.coordinator.qtable, self._cq, self._cn, lo, t)
        self.agents[slot] = agent
        self.refresh(slot)

    def serves(self, agent: Any) -> bool:
        """Whether ``agent`` may sit in this batch: the batch's learner config, and an env config that differs
        from the batch's in the fields that draw maps at most (the learner does not read them)."""
        return agent.config == self.config and (agent.env_config == self.env_config or
                                                step_part(agent.env_config) == self._env_step)

    @staticmethod
    def _rehome(qt: Any, q: np.ndarray, n: np.ndarray, lo: int, t: int) -> None:
        qt.rehome(q[lo:lo + t], n[lo:lo + t])

    def refresh(self, slot: int) -> None:
        """Re-read ``slot``'s generators (after the learner was reseeded or loaded)."""
        agent = self.agents[slot]
        coord = agent.coordinator
        rngs = [agent.layer.train_rng, agent.layer.eval_rng]
        if coord.learns:
            rngs += [coord.strategy.rng, coord.eval_rng]
        for k, rng in enumerate(rngs):
            self._gens[k, slot] = generator_handle(rng)

    # ------------------------------------------------------------------ per step
    def context(self, x: np.ndarray, slots: np.ndarray, robots: np.ndarray, alone: np.ndarray | None = None
                ) -> Context:
        """The context of observation rows ``x`` ``(m, D)`` of robots ``robots`` of the learners in ``slots``
        (rows of one learner contiguous, in the order that learner alone would see them; ``alone``, if the
        caller knows it, marks the rows that are their learner's only row). NaN or inf raise ``ValueError``
        naming the rows."""
        if alone is None:
            seg = segments_of(slots)
            alone = np.zeros(len(slots), bool)
            alone[seg[:-1][np.diff(seg) == 1]] = True
        states, allowed, applicable, flags = self.step.context_rows(x, robots, self.n_robots, alone)
        if flags:
            from swarmpqa.learning._context_kernels import NOT_FINITE

            if flags & NOT_FINITE:
                bad = np.flatnonzero(~np.isfinite(np.asarray(x, float)).all(axis=1))
                raise ValueError(f"observation rows {bad.tolist()} contain NaN or inf")
            raise ValueError(f"robots must lie in [0, {self.n_robots})")
        tables = slots * self.tables_per_slot + self._robot_table[robots]
        return Context(tables, tables * self.n_states, states, allowed, applicable)

    def select(self, ctx: Context, slots: np.ndarray, training: bool) -> tuple[np.ndarray, np.ndarray]:
        """``(behaviour, actions)`` of every row: the training draw (``training``) or the evaluation choice of
        each row's learner (all of them in that mode)."""
        agent = self._any_agent(slots)
        if bool(agent.training) != bool(training):
            raise ValueError(f"the learners of these rows are not in {'training' if training else 'evaluation'} "
                             "mode")
        stochastic = training or self.config.evaluation == "stochastic"
        gens_b = self._gens[0 if training else 1]
        gens_c = self._gens[2 if training else 3] if self.coordinator_learns and stochastic else _NO_GEN
        coord, sel = self._records(agent)
        return _sel.select(coord, sel, stochastic, (self.q_rows, self.n_rows, self.cq_rows, self.cn_rows),
                           tuple(ctx), (gens_c, gens_b, slots))  # TableRows, Context, Draws as plain tuples

    def _records(self, agent: Any) -> tuple:
        """The kernels' records for the mode ``agent`` is in (every learner of the batch has the same)."""
        key = (bool(agent.training), agent.subtask)
        got = self._record_cache.get(key)
        if got is None:
            got = self._record_cache[key] = (self.step.coordination(agent), self.step.selection(agent))
        return got

    def update(self, ctx: Context, behaviour: np.ndarray, actions: np.ndarray, terms: np.ndarray, nxt: Context,
               terminal: np.ndarray, slots: np.ndarray) -> None:
        """One batched Q update of every row's learner (``LayeredQAgent._update`` of each): ``terms`` ``(m, 4)``
        the reward terms (static, dynamic, goal, task), ``terminal`` ``(m,)`` no bootstrap."""
        if not len(slots):
            return
        agent = self._any_agent(slots)
        learns = self.coordinator_learns and agent.subtask is None
        q = agent.qtable
        table = (self._q.reshape(-1), self._n.reshape(-1), q.n_actions, q.n_states, float(q.gamma))  # Table's fields
        coord_table, rewards = _NO_TABLE, None
        if learns:
            cq = agent.coordinator.qtable
            coord_table = (self._cq.reshape(-1), self._cn.reshape(-1), cq.n_actions, cq.n_states,  # Table's fields
                           float(cq.gamma))
            if self.step.coord_term[0] < 0:  # several weighted terms: numpy's dot per learner (BLAS rounds by rows)
                rewards = np.empty(len(slots))
                bounds = segments_of(slots).tolist()
                for a, b in zip(bounds[:-1], bounds[1:]):
                    rewards[a:b] = terms[a:b].dot(agent.coordinator_weights)
        self.step.update(agent, ctx, behaviour, actions, terms, nxt, terminal, (table, coord_table), rewards)

    def _any_agent(self, slots: np.ndarray) -> Any:
        agent = self.agents[int(slots[0])] if len(slots) else next(a for a in self.agents if a is not None)
        if agent is None:
            raise ValueError(f"slot {int(slots[0])} holds no learner")
        return agent
