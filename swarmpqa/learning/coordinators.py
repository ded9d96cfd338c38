"""Behaviour coordination: which basic behaviour drives each robot this step.

* :class:`FixedPriorityCoordinator` -- subsumption, the baseline. Danger decides: a static danger level
  at or above ``fixed_static_level`` hands control to static avoidance, a robot danger level at or above
  ``fixed_dynamic_level`` to dynamic avoidance (the higher level wins, static wins ties), otherwise goal
  approach drives. Disabled behaviours never win.
* :class:`LearnedCoordinator` -- the paper's coordination learning (its Fig. 2): a Q-table over the
  enabled behaviours on the compact coordinator state (static danger, robot danger, goal sector) of
  :class:`~swarmpqa.learning.discretize.CoordinatorDiscretiser`, trained on the task reward (or the mix
  in ``coordinator_reward``). Its selection is a strategy of :mod:`swarmpqa.learning.strategies`; with
  ``pqa`` (the default) the prior is the fixed-priority choice, weighted by ``coordinator_prior``, so an
  untrained coordinator starts out close to the subsumption baseline and the task reward moves it from
  there (the coordinator's choice has no ``min_prob`` floor). With ``coordinator_mask`` only
  *applicable* behaviours compete: static avoidance when a static
  danger is sensed, dynamic avoidance when a robot is, goal approach always (so a lone robot never
  wastes a step on dynamic avoidance); the bootstrap max runs over the same set.

Both work on all robots at once. Every quantity they need is a function of the coordinator state, so
it is tabulated once per state (choice, prior, mask) and a step is a table lookup.
"""

from __future__ import annotations

import numpy as np

from swarmpqa.learning import _kernels as _k
from swarmpqa.learning.config import LayeredQConfig
from swarmpqa.learning.discretize import CoordinatorDiscretiser
from swarmpqa.learning.qtable import QTable
from swarmpqa.learning.strategies import Strategy

_NO_MASK = np.zeros((1, 1), bool)
_ZERO = np.zeros(1)
_NO_ROWS = np.zeros((0, 1), bool)


class FixedPriorityCoordinator:
    """Subsumption by danger level (see the module docstring)."""

    name = "fixed"
    learns = False

    def __init__(self, behaviours: tuple[str, ...], config: LayeredQConfig,
                 discretiser: CoordinatorDiscretiser) -> None:
        self.behaviours = behaviours
        self.discretiser = discretiser
        self._has = {b: b in behaviours for b in ("static", "dynamic", "goal")}
        self._index = {b: i for i, b in enumerate(behaviours)}
        self._static_level = config.fixed_static_level
        self._dynamic_level = config.fixed_dynamic_level
        fallback = "goal" if self._has["goal"] else behaviours[0]
        self._fallback = self._index[fallback]
        static_lv, robot_lv = discretiser.state_levels()
        self.choice_table = self.choose_from_levels(static_lv, robot_lv)  # (S,) behaviour per state

    def choose_from_levels(self, static_level: np.ndarray, robot_level: np.ndarray,
                           allowed: frozenset[str] | None = None) -> np.ndarray:
        """Behaviour index per robot for the given danger levels (``allowed`` restricts the winners)."""
        ok = self._has if allowed is None else {b: self._has[b] and b in allowed for b in self._has}
        n = len(static_level)
        zero = np.zeros(n, np.int64)
        s = np.where(static_level >= self._static_level, static_level, 0) if ok["static"] else zero
        d = np.where(robot_level >= self._dynamic_level, robot_level, 0) if ok["dynamic"] else zero
        out = np.full(n, self._fallback, np.int64)
        if ok["dynamic"]:
            out[(d > s)] = self._index["dynamic"]
        if ok["static"]:
            out[(s >= d) & (s > 0)] = self._index["static"]
        return out

    def choose(self, states: np.ndarray, tables: np.ndarray, training: bool) -> np.ndarray:
        """Behaviour index per robot for coordinator states ``states`` ``(n,)``."""
        return self.choice_table[states]


class LearnedCoordinator(FixedPriorityCoordinator):
    """Q-learning over the behaviours (see the module docstring)."""

    name = "learned"
    learns = True

    def __init__(self, behaviours: tuple[str, ...], config: LayeredQConfig,
                 discretiser: CoordinatorDiscretiser, n_tables: int, strategy: Strategy) -> None:
        super().__init__(behaviours, config, discretiser)
        self.qtable = QTable(n_tables, discretiser.n_states, len(behaviours), config.gamma,
                             config.learning_rate)
        n_states, nb = discretiser.n_states, len(behaviours)
        self.prior_table = np.zeros((n_states, nb))  # (S, B) logits
        self.prior_table[np.arange(n_states), self.choice_table] = float(config.coordinator_prior)
        self.mask_table = np.ones((n_states, nb), bool)  # (S, B) applicable behaviours
        if config.coordinator_mask:
            static_lv, robot_lv = discretiser.state_levels()
            for b, lv in (("static", static_lv), ("dynamic", robot_lv)):
                if b in self._index and "goal" in self._index:
                    self.mask_table[:, self._index[b]] = lv >= 1
        self._masked = not self.mask_table.all()
        self._stochastic_eval = config.evaluation == "stochastic"
        self._zero_rows: dict[int, np.ndarray] = {}
        self.set_strategy(strategy)

    def set_strategy(self, strategy: Strategy) -> None:
        """Install the training strategy (and derive its greedy evaluation counterpart).

        Per coordinator state the prior and the mask fold into one logit offset (``-inf`` for an
        inapplicable behaviour), so a choice is ``softmax(q_scale * Q + offset)``: no ``min_prob`` floor
        here, the masked behaviours must stay at exactly 0. Epsilon-greedy takes the general path.
        """
        self.strategy = strategy
        masked = np.where(self.mask_table, 0.0, -np.inf)
        self._modes = {}
        evaluation = strategy if self._stochastic_eval else strategy.greedy()
        for training, s in ((True, strategy), (False, evaluation)):
            offset = None if s.epsilon else s.prior_scale * self.prior_table + masked
            self._modes[training] = (s, offset, np.array([s.q_scale]))

    def choose(self, states: np.ndarray, tables: np.ndarray, training: bool) -> np.ndarray:
        s, offset, q_scale = self._modes[training]
        if offset is None:
            q = self.qtable.values(tables, states)
            mask = self.mask_table.take(states, axis=0) if self._masked else None
            return s.select(q, self.prior_table.take(states, axis=0), mask)
        n = len(states)
        z = _k.logits(self.qtable.q_rows, self.qtable.rows(tables, states), self._zeros(n),
                      q_scale, offset, states, True, _NO_MASK, False)
        np.exp(z, out=z)  # softmax(q_scale * Q + offset), drawn as strategies.sample does
        return _k.sample_weights(z, self._zeros(n), _ZERO, _ZERO, _NO_MASK, False, s.rng.random(n))

    def _zeros(self, n: int) -> np.ndarray:
        got = self._zero_rows.get(n)
        if got is None:
            got = self._zero_rows[n] = np.zeros(n, np.int64)
        return got

    def learn(self, tables: np.ndarray, states: np.ndarray, behaviours: np.ndarray, rewards: np.ndarray,
              next_states: np.ndarray, terminal: np.ndarray, unique: bool) -> None:
        q = self.qtable
        if q.learning_rate is not None and not unique:  # the constant-rate batch formula (numpy)
            q.update(tables, states, behaviours, rewards, next_states, terminal, unique=unique,
                     valid_next=self.mask_table[next_states] if self._masked else None)
            return
        # the bootstrap max runs over the behaviours applicable in the next state
        _k.table_update(q._q_flat, q._n_flat, q.n_states, q.n_actions, tables, states, behaviours,
                        np.asarray(rewards, dtype=float), next_states, terminal,
                        self.mask_table if self._masked else _NO_ROWS, q.gamma,
                        0.0 if q.learning_rate is None else float(q.learning_rate), unique)
