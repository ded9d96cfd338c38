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
  there. Its greedy choice is the best experienced behaviour, ties to the fixed-priority one.

Which behaviours may compete (:meth:`FixedPriorityCoordinator.applicable`, both coordinators):

* with ``coordinator_mask``, only *applicable* ones: static avoidance where a static danger is sensed,
  dynamic avoidance where a robot is, goal approach where the shield leaves it an action;
* with ``override_level`` ``L`` > 0, a danger of level ``L`` or more hands control to its avoidance
  behaviour outright (the higher danger wins, static wins ties): learning *when* to avoid is left to
  the band below ``L``, where a wrong choice costs a detour, not a crash.

A learned coordinator learns and bootstraps over the same applicable sets. Every quantity but the
shield's verdict is a function of the coordinator state, so it is tabulated once per state and a step
is a table lookup.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmpqa.learning.config import LayeredQConfig
from swarmpqa.learning.discretize import CoordinatorDiscretiser
from swarmpqa.learning.qtable import QTable
from swarmpqa.learning.strategies import Strategy, greedy_choice, sample, weights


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
        self.mask_table = self._applicable_table(config, static_lv, robot_lv)  # (S, B)
        self._goal = self._index.get("goal")
        # the order in which a masked-out choice falls back: static, dynamic, goal
        self._order = [self._index[b] for b in ("static", "dynamic", "goal") if b in self._index]

    @property
    def order(self) -> np.ndarray:
        """``(B',)`` int64: the behaviours a masked-out choice falls back to, in order (static, dynamic, goal)."""
        return np.array(self._order, np.int64)

    def kernel_params(self) -> dict[str, Any]:
        """The coordinator's part of the context kernel's ``ContextParams``: goal approach's index (-1 without
        it), the first fallback and the applicability table ``(S * B,)``."""
        return dict(goal=-1 if self._goal is None else int(self._goal), order0=int(self._order[0]),
                    mask_table=np.ascontiguousarray(np.asarray(self.mask_table, bool).ravel()))

    def _applicable_table(self, config: LayeredQConfig, static_lv: np.ndarray, robot_lv: np.ndarray) -> np.ndarray:
        n_states, nb = len(static_lv), len(self.behaviours)
        mask = np.ones((n_states, nb), bool)
        if config.coordinator_mask and "goal" in self._index:
            for b, lv in (("static", static_lv), ("dynamic", robot_lv)):
                if b in self._index:
                    mask[:, self._index[b]] = lv >= 1
        level = config.override_level
        if level:
            static_wins = (static_lv >= level) & (static_lv >= robot_lv) & self._has["static"]
            robot_wins = (robot_lv >= level) & ~static_wins & self._has["dynamic"]
            for wins, b in ((static_wins, "static"), (robot_wins, "dynamic")):
                if b in self._index:
                    mask[wins] = False
                    mask[wins, self._index[b]] = True
        mask[~mask.any(axis=1)] = True
        return mask

    def applicable(self, states: np.ndarray, goal_safe: np.ndarray | None = None) -> np.ndarray:
        """``(n, B)`` the behaviours that may drive each robot (see the module docstring)."""
        mask = self.mask_table.take(states, axis=0)  # a copy
        if goal_safe is not None and self._goal is not None and not goal_safe.all():
            drop = ~goal_safe
            mask[drop, self._goal] = False
            empty = ~mask.any(axis=1)
            if empty.any():  # goal approach was the only candidate: the first avoidance behaviour drives
                mask[empty, self._order[0]] = True
        return mask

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

    def _first_allowed(self, choice: np.ndarray, mask: np.ndarray) -> np.ndarray:
        bad = ~mask[np.arange(len(choice)), choice]
        if bad.any():
            order = np.array(self._order)
            choice = choice.copy()
            choice[bad] = order[mask[bad][:, order].argmax(axis=1)]
        return choice

    def choose(self, states: np.ndarray, tables: np.ndarray, training: bool,
               mask: np.ndarray | None = None) -> np.ndarray:
        """Behaviour index per robot for coordinator states ``states`` ``(n,)`` (``mask``: applicable)."""
        choice = self.choice_table.take(states)
        return choice if mask is None else self._first_allowed(choice, mask)


class LearnedCoordinator(FixedPriorityCoordinator):
    """Q-learning over the behaviours (see the module docstring)."""

    name = "learned"
    learns = True

    def __init__(self, behaviours: tuple[str, ...], config: LayeredQConfig,
                 discretiser: CoordinatorDiscretiser, n_tables: int, strategy: Strategy,
                 eval_rng: np.random.Generator | None = None) -> None:
        super().__init__(behaviours, config, discretiser)
        self.qtable = QTable(n_tables, discretiser.n_states, len(behaviours), config.gamma,
                             config.learning_rate)
        n_states, nb = discretiser.n_states, len(behaviours)
        self.prior_table = np.zeros((n_states, nb))  # (S, B) logits
        self.prior_table[np.arange(n_states), self.choice_table] = float(config.coordinator_prior)
        self._stochastic_eval = config.evaluation == "stochastic"
        self.set_strategy(strategy, eval_rng)

    def set_strategy(self, strategy: Strategy, eval_rng: np.random.Generator | None = None) -> None:
        """Install the training strategy and the evaluation generator (greedy ties, frozen draws)."""
        self.strategy = strategy
        self.eval_rng = eval_rng if eval_rng is not None else np.random.default_rng()

    def choose(self, states: np.ndarray, tables: np.ndarray, training: bool,
               mask: np.ndarray | None = None) -> np.ndarray:
        mask = self.mask_table.take(states, axis=0) if mask is None else mask
        rows = self.qtable.rows(tables, states)
        q = self.qtable.q_rows.take(rows, axis=0)
        prior = self.prior_table.take(states, axis=0)
        s = self.strategy
        if training or self._stochastic_eval:
            rng = s.rng if training else self.eval_rng
            p = weights(q, prior if s.prior_scale else None, s.q_scale, s.prior_scale, s.epsilon, 0.0, mask)
            return sample(p, rng.random(len(states)))
        experienced = self.qtable.n_rows.take(rows, axis=0) > 0
        return greedy_choice(q, mask, None, experienced, prior)

    def learn(self, tables: np.ndarray, states: np.ndarray, behaviours: np.ndarray, rewards: np.ndarray,
              next_states: np.ndarray, terminal: np.ndarray, next_mask: np.ndarray, unique: bool) -> None:
        """One batch of coordinator transitions; the bootstrap max runs over ``next_mask`` ``(n, B)``."""
        self.qtable.update(tables, states, behaviours, np.asarray(rewards, dtype=float), next_states, terminal,
                           unique=unique, valid_next=next_mask)
