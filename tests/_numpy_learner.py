"""The layered learner's step written in numpy, component by component: the oracle of the compiled step.

:class:`~swarmpqa.learning.agent.LayeredQAgent` runs its step as kernel calls only
(:mod:`swarmpqa.learning.compiled`). :func:`numpy_twin` turns a learner into one that runs the same step
through each component's own numpy methods instead -- the feature extractor's ``values``, the state
encoder's ``encode``, the action rules' ``allowed``, the coordinator's ``applicable`` / ``choose`` /
``learn``, the behaviour layer's ``select``, the Q table's ``batch_update`` -- the readable definition of
every rule, which ``tests/test_learning_compiled.py`` holds the kernels to, action for action and table
for table. Its ``exp`` and ``arctan2`` are libm's (:mod:`swarmpqa.libm`), as the kernels' are.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmpqa.learning.agent import LayeredQAgent
from swarmpqa.learning.compiled import StepContext
from swarmpqa.learning.features import stack_observations


class NumpyLayeredQAgent(LayeredQAgent):
    """A :class:`LayeredQAgent` whose context, selection and update are the numpy formulation (its
    ``compiled`` step is built but not run by the dict methods)."""

    def _context(self, observations, names, fallback=None) -> StepContext:
        key = tuple(names)
        got = self._tables_of.get(key)
        if got is None:
            idx = np.fromiter((self.agent_index[a] for a in names), np.int64, len(names))
            tables = np.zeros(len(names), np.int64) if self.config.shared_table else idx
            got = self._tables_of[key] = (tables, tables * self.qtable.n_states)
        x = stack_observations(observations, names, self.geometry.layout.size, fallback, check_finite=True)
        values = self.extractor.values(x)
        states = self.encoder.encode(values)
        allowed, goal_safe = self.rules.allowed(x, values)
        applicable = self.coordinator.applicable(states[:, len(self.behaviours)], goal_safe)
        return StepContext(names, got[0], got[1], states, allowed, applicable)

    def _rows_of(self, n: int) -> np.ndarray:
        """Flat offset of each row of the ``(n, 2B + 1)`` encoded states."""
        return np.arange(n, dtype=np.int64) * (2 * len(self.behaviours) + 1)

    def _choose_behaviour(self, ctx: StepContext) -> np.ndarray:
        coord_states = ctx.states[:, len(self.behaviours)]
        if self.subtask is None:
            return self.coordinator.choose(coord_states, ctx.tables, self.training, ctx.applicable)
        if self.subtask == "goal":
            return np.full(len(ctx.names), self.behaviours.index("goal"), np.int64)
        levels = self.coord_discretiser.levels(coord_states)
        choice = self.coordinator.choose_from_levels(*levels, allowed=frozenset((self.subtask, "goal")))
        goal = self.behaviours.index("goal")
        # where the shield leaves goal approach no action, the sub-task's behaviour drives
        return np.where(ctx.applicable[:, goal] | (choice != goal), choice, self.behaviours.index(self.subtask))

    def _select(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        behaviour = self._choose_behaviour(ctx)
        n = len(behaviour)
        at = self._rows_of(n) + behaviour
        rows = ctx.base + ctx.states.take(at)
        prior = ctx.states.take(at + len(self.behaviours) + 1)
        allowed = ctx.allowed[np.arange(n), behaviour]
        return behaviour, self.layer.select(behaviour, rows, prior, allowed, self.training)

    def _update(self, ctx: StepContext, behaviour: np.ndarray, acts: np.ndarray, terms: np.ndarray,
                nxt: StepContext, terminal: np.ndarray) -> None:
        cols = self.learning_columns(behaviour)
        unique = not self.config.shared_table
        q, nb, n = self.qtable, len(self.behaviours), len(acts)
        if cols is None:  # every behaviour learns from this step with its own reward: one (n, B) batch
            rows = ctx.base[:, None] + ctx.states[:, :nb]
            next_rows = nxt.base[:, None] + nxt.states[:, :nb]
            r = terms.take(self.layer.term_columns, axis=1)
            flat = (rows * q.n_actions + acts[:, None]).ravel()
            valid = nxt.allowed.reshape(n * nb, q.n_actions)
            q.batch_update(flat, next_rows.ravel(), r.ravel(), terminal, nb, valid, np.arange(n * nb), unique)
        elif len(cols):
            at = self._rows_of(n) + cols
            rows = ctx.base + ctx.states.take(at)
            next_rows = nxt.base + nxt.states.take(at)
            r = terms[np.arange(n), self.layer.term_columns[cols]]
            valid = nxt.allowed[np.arange(n), cols]
            q.batch_update(rows * q.n_actions + acts, next_rows, r, terminal, 1, valid, np.arange(n), unique)
        if self.coordinator.learns and self.subtask is None:
            c = len(self.behaviours)
            self.coordinator.learn(ctx.tables, ctx.states[:, c], behaviour, terms.dot(self.coordinator_weights),
                                   nxt.states[:, c], terminal, nxt.applicable, unique)


def numpy_twin(agent: Any) -> Any:
    """``agent`` (a :class:`LayeredQAgent`), turned in place into a :class:`NumpyLayeredQAgent`."""
    agent.__class__ = NumpyLayeredQAgent
    return agent
