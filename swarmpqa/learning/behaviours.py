"""The basic behaviours of every robot -- static avoidance, dynamic avoidance, goal approach -- as one layer.

Each behaviour has its own state abstraction (:mod:`swarmpqa.learning.discretize`), its own reward term
(``static``, ``dynamic``, ``goal`` of ``infos[a]["reward_terms"]``), its own selection strategy, its own
prior (the PQA ranking by the static repulsion for static avoidance, by the repulsion from the predicted
robots for dynamic avoidance, by the goal bearing for goal approach; a prior only matters to a strategy
that uses one, ``pqa``) and its own allowed actions (:mod:`swarmpqa.learning.actions`).

For speed the layer keeps all behaviours in one :class:`~swarmpqa.learning.qtable.QTable` (behaviour ``j``
owns the states ``[offset_j, offset_j + n_states_j)``) and all prior tables in one stacked array, so that
choosing an action for every robot -- whichever behaviour drives it -- is one gather and one draw.

Selection (:meth:`BehaviourLayer.select`): while training, each row follows its behaviour's strategy,
drawn with the layer's training generator; in evaluation either the greedy choice of
:func:`~swarmpqa.learning.strategies.greedy_choice` (``evaluation="greedy"``: best Q among the experienced
allowed actions, ties by ``greedy_fallback``) or the training strategies' own draws, frozen
(``"stochastic"``), both with a separate evaluation generator, so evaluating never changes what a later
training step draws.
"""

from __future__ import annotations

import numpy as np

from swarmpqa.learning.config import LayeredQConfig
from swarmpqa.learning.discretize import LinearDiscretiser, make_discretiser
from swarmpqa.learning.features import SensorGeometry
from swarmpqa.learning.priors import PriorTable
from swarmpqa.learning.qtable import QTable
from swarmpqa.learning.strategies import MixedSelector, Strategy, greedy_choice, make_strategy

TERMS = ("static", "dynamic", "goal", "task")


class PriorIndex(LinearDiscretiser):
    """The row of a behaviour's prior in the layer's stacked prior table, as threshold terms.

    The row is the offset of the behaviour's table plus the number of breakpoints ``<=`` the direction
    (``turn_column``); robots with nothing in view get the table's "clear" row (a direction of 0 falls in
    interval 0, so the clear test just adds ``clear_row``). Without a direction column the row is the
    clear row for everyone (a behaviour whose prior nobody uses).
    """

    def __init__(self, table: PriorTable, offset: int, turn_column: str | None,
                 clear_terms: list[tuple[str, float, float]], clear_bias: float = 0.0) -> None:
        super().__init__()
        self.name = f"prior:{table.kind}"
        self.n_states = len(table.rows)
        self.bias = offset + clear_bias
        if turn_column is None:
            self.bias = offset + (table.clear_row or 0)
            return
        self.terms = [(turn_column, float(t), 1.0) for t in table.breakpoints] + clear_terms


class BehaviourLayer:
    """All enabled behaviours of all robots: tables, strategies, priors (see the module docstring)."""

    def __init__(self, config: LayeredQConfig, geometry: SensorGeometry, n_tables: int,
                 columns: dict[str, int]) -> None:
        self.config = config
        self.names = config.behaviours
        lay = geometry.layout
        self.discretisers: list[LinearDiscretiser] = [
            make_discretiser(b, config, lay.n_rays, lay.k_neighbors) for b in self.names]
        sizes = [d.n_states for d in self.discretisers]
        self.offsets = np.cumsum([0] + sizes[:-1]).astype(np.int64)
        self.n_actions = len(geometry.turn_angles)
        self.qtable = QTable(n_tables, int(sum(sizes)), self.n_actions, config.gamma, config.learning_rate)
        self.term_columns = np.array([TERMS.index(b) for b in self.names])
        turns = np.asarray(geometry.turn_angles)
        self.prior_tables = [PriorTable("goal" if b == "goal" else "pqa", turns, config.rank_decay,
                                        config.turnaround_deg, config.rank_rule) for b in self.names]
        sizes = [len(t.rows) for t in self.prior_tables]
        offsets = np.cumsum([0] + sizes[:-1]).tolist()
        self._prior_rows = np.vstack([t.rows for t in self.prior_tables])  # (sum of rows, A)
        self._prior_sizes = sizes
        self.prior_indexers = [self._indexer(b, t, o, geometry, columns)
                               for b, t, o in zip(self.names, self.prior_tables, offsets)]

    @staticmethod
    def _indexer(behaviour: str, table: PriorTable, offset: int, geometry: SensorGeometry,
                 columns: dict[str, int]) -> PriorIndex:
        if behaviour == "goal":
            return PriorIndex(table, offset, "goal_turn", [])
        if behaviour == "static":  # clear: every front reading at max range
            return PriorIndex(table, offset, "static_turn",
                              [("front_range", geometry.max_range, table.clear_row)])
        if "dynamic_turn" not in columns:
            return PriorIndex(table, offset, None, [])
        # clear: no robot sensed (the nearest slot is empty)
        return PriorIndex(table, offset, "dynamic_turn", [("nb_present0", 0.5, -table.clear_row)],
                          clear_bias=table.clear_row)

    # ------------------------------------------------------------------ strategies
    def set_generators(self, train_rng: np.random.Generator, eval_rng: np.random.Generator) -> None:
        """(Re)build the strategies: the behaviours share ``train_rng`` (one draw serves the swarm);
        evaluation draws (greedy ties, frozen stochastic draws) come from ``eval_rng``."""
        cfg = self.config
        self.strategies: list[Strategy] = [
            make_strategy(cfg.strategy_of(b), train_rng, k=cfg.k, epsilon=cfg.epsilon, min_prob=cfg.min_prob)
            for b in self.names]
        frozen = [make_strategy(cfg.strategy_of(b), eval_rng, k=cfg.k, epsilon=cfg.epsilon, min_prob=cfg.min_prob)
                  for b in self.names]
        self._train = MixedSelector(self.strategies)
        self._frozen = MixedSelector(frozen)
        self.eval_rng = eval_rng
        self._uses_prior = np.array([s.uses_prior for s in self.strategies])

    @property
    def train_rng(self) -> np.random.Generator:
        """The generator the behaviours draw from while training (:meth:`set_generators`)."""
        return self._train.rng

    def selection(self, training: bool) -> tuple:
        """The selection kernel's ``Selection`` record (a plain tuple) for training or evaluation, the
        numbers :meth:`select` draws with: the mode's strategy constants, the fading prior's ``c`` (0 when
        it does not fade or evaluation), the stacked prior rows, which behaviours break greedy ties by the
        prior, and whether greedy evaluation keeps to experienced actions."""
        cfg = self.config
        sel = self._train if training else self._frozen
        fade = float(cfg.prior_fade) if training and sel.uses_prior else 0.0
        prior_tie = self._uses_prior & (cfg.greedy_fallback == "prior")
        return (*sel.kernel_params(), fade, self._prior_rows, prior_tie, cfg.greedy_scope == "experienced")

    # ------------------------------------------------------------------ per step
    def select(self, which: np.ndarray, rows: np.ndarray, prior_rows: np.ndarray, allowed: np.ndarray,
               training: bool) -> np.ndarray:
        """Actions for robots driven by behaviours ``which`` ``(n,)``, whose Q rows are ``rows`` (flat table
        rows), whose prior rows (in the stacked prior table) are ``prior_rows`` and whose allowed actions
        are ``allowed`` ``(n, A)``."""
        q = self.qtable.q_rows.take(rows, axis=0)  # (n, A)
        prior = self._prior_rows.take(prior_rows, axis=0)
        if training:
            fade = self.config.prior_fade
            if fade > 0 and self._train.uses_prior:
                # the prior is a guess for states without experience: its log-weights shrink as c / (c + n)
                visits = self.qtable.n_rows.take(rows, axis=0).sum(axis=1)
                prior = prior * (fade / (fade + visits))[:, None]
            return self._train.select(which, q, prior, allowed)
        if self.config.evaluation == "stochastic":
            return self._frozen.select(which, q, prior, allowed)
        experienced = None
        if self.config.greedy_scope == "experienced":
            experienced = self.qtable.n_rows.take(rows, axis=0) > 0
        acts = greedy_choice(q, allowed, self.eval_rng.random(len(rows)), experienced)
        if self.config.greedy_fallback == "prior":
            # ties to the prior where the behaviour's strategy has one (pqa); the others stay uniform
            by_prior = greedy_choice(q, allowed, None, experienced, prior)
            acts = np.where(self._uses_prior.take(which), by_prior, acts)
        return acts

    def table(self, name: str) -> np.ndarray:
        """The ``(n_tables, n_states, n_actions)`` view of behaviour ``name``'s Q-values."""
        j = self.names.index(name)
        lo = int(self.offsets[j])
        return self.qtable.q[:, lo:lo + self.discretisers[j].n_states]
