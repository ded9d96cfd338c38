"""The layered Q-learner for a whole swarm (:class:`LayeredQAgent`) and its factories.

Each robot runs the paper's layered architecture (its Figs. 1-2): three basic behaviours -- static
avoidance, dynamic avoidance, goal approach -- each a tabular Q-learner on its own state abstraction and
its own reward term, and a coordinator that picks which behaviour acts. All robots are served at once:
one ``(n, D)`` observation array per step, one feature pass, one Q gather, one vectorised draw, one
batched update (no Python loop over robots beyond reading the dicts). The tables of all behaviours live
in one :class:`~swarmpqa.learning.qtable.QTable` (behaviour ``j`` owns the state range
``[offset_j, offset_j + n_states_j)``), one per robot or one shared (``shared_table``).

Usage (the :class:`swarmpqa.policy.Policy` protocol)::

    agent = make_layered_pqa(env, seed=0)
    obs, infos = env.reset(seed=0)
    agent.reset(obs, infos)
    while env.agents:
        actions = agent.act(obs, infos)
        nxt, rew, term, trunc, infos = env.step(actions)
        agent.learn(obs, actions, rew, nxt, term, trunc, infos)
        obs = nxt

``act`` answers only for robots still in their period (it skips robots whose ``infos`` outcome ended the
period, or, without infos, those ``learn`` saw terminate), so the swarm may shrink as robots finish.
``learn`` takes the reward terms from ``infos[a]["reward_terms"]``; terminated robots get a terminal
update (no bootstrap), truncated ones bootstrap. The features of ``next_observations`` are kept for the
next ``act`` when it is called with that same dict, so each observation is processed once.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarmpqa.config import SwarmConfig
from swarmpqa.learning.config import LayeredQConfig, make_config
from swarmpqa.learning.coordinators import FixedPriorityCoordinator, LearnedCoordinator
from swarmpqa.learning.discretize import CoordinatorDiscretiser, make_discretiser
from swarmpqa.learning.features import FeatureExtractor, SensorGeometry, stack_observations
from swarmpqa.learning.priors import PriorTable
from swarmpqa.learning.qtable import QTable
from swarmpqa.learning.strategies import MixedSelector, make_strategy

TERMS = ("static", "dynamic", "goal", "task")


@dataclass
class _Context:
    """What one observation dict turned into (rows follow ``names``)."""

    names: list[str]
    tables: np.ndarray  # (n,) table of each robot
    base: np.ndarray  # (n,) first row of that table in the flat (T*S, A) view
    states: np.ndarray  # (n, B) state of each behaviour, offsets included
    prior_idx: np.ndarray | None  # (n, B) row of the stacked prior table
    levels: tuple[np.ndarray, np.ndarray]  # coordinator danger levels
    coord_states: np.ndarray  # (n,) coordinator state
    source: Any = None  # the observation dict this came from

    def subset(self, keep: np.ndarray) -> _Context:
        pick = np.flatnonzero(keep)
        return _Context([self.names[i] for i in pick], self.tables[keep], self.base[keep], self.states[keep],
                        None if self.prior_idx is None else self.prior_idx[keep],
                        (self.levels[0][keep], self.levels[1][keep]),
                        self.coord_states[keep], self.source)


class LayeredQAgent:
    """Layered tabular Q-learning with PQA (or another strategy) for every robot of a swarm.

    ``env_config`` is the env's :class:`~swarmpqa.config.SwarmConfig` (sensor geometry and actions),
    ``agents`` the env's ``possible_agents`` (fixed order: robot i owns table i), ``config`` the learner's
    :class:`~swarmpqa.learning.config.LayeredQConfig`, ``seed`` seeds every generator.
    """

    def __init__(self, env_config: SwarmConfig, agents: Sequence[str], config: LayeredQConfig | None = None,
                 seed: int | None = None) -> None:
        if not isinstance(env_config, SwarmConfig):
            raise ValueError(f"env_config must be a SwarmConfig, got {type(env_config).__name__}")
        self.config = config if config is not None else LayeredQConfig()
        if not isinstance(self.config, LayeredQConfig):
            raise ValueError(f"config must be a LayeredQConfig, got {type(self.config).__name__}")
        agents = list(agents)
        if not agents or len(set(agents)) != len(agents):
            raise ValueError(f"agents must be a non-empty list of distinct names, got {agents!r}")
        cfg = self.config
        self.env_config = env_config
        self.geometry = SensorGeometry.from_config(env_config)
        self.agent_names = agents
        self.agent_index = {a: i for i, a in enumerate(agents)}
        self.n_actions = len(self.geometry.turn_angles)
        self.behaviours = cfg.behaviours
        lay = self.geometry.layout
        self.discretisers = [make_discretiser(b, cfg, lay.n_rays, lay.k_neighbors) for b in self.behaviours]
        sizes = [d.n_states for d in self.discretisers]
        self.offsets = np.cumsum([0] + sizes[:-1]).astype(np.int64)
        self.n_tables = 1 if cfg.shared_table else len(agents)
        self.qtable = QTable(self.n_tables, int(sum(sizes)), self.n_actions, cfg.gamma, cfg.learning_rate)
        self._term_cols = np.array([TERMS.index(b) for b in self.behaviours])
        weights = dict(cfg.coordinator_reward)
        self._coord_w = np.array([weights.get(t, 0.0) for t in TERMS])
        want_dyn = "dynamic" in self.behaviours and cfg.dynamic_strategy == "pqa"
        self.extractor = FeatureExtractor(self.geometry, cfg.dynamic_neighbors, cfg.predict_steps, want_dyn)
        self._build_priors()
        self.coord_discretiser = CoordinatorDiscretiser(cfg)
        self.training = True
        self.subtask: str | None = None  # set by two-phase pre-training (swarmpqa.learning.training)
        self.pretrained = False
        self._lifelong = env_config.scenario.lifelong
        self._crash_ends = env_config.crash_ends_period
        self.seed(seed)
        self.reset()

    # ------------------------------------------------------------------ construction helpers
    def _build_priors(self) -> None:
        """Stack the behaviours' prior tables into one, so a step needs a single gather."""
        cfg, turns = self.config, np.asarray(self.geometry.turn_angles)
        tables, offsets, start = [], [], 0
        for b in self.behaviours:
            kind = "goal" if b == "goal" else "pqa"
            t = PriorTable(kind, turns, cfg.rank_decay, cfg.turnaround_deg)
            tables.append(t)
            offsets.append(start)
            start += len(t.rows)
        self.prior_tables = tables
        self._prior_offsets = offsets
        self._prior_rows = np.vstack([t.rows for t in tables])

    def seed(self, seed: int | None) -> None:
        """Reseed every generator (one per behaviour strategy and one for the coordinator)."""
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                                 or seed < 0):
            raise ValueError(f"seed must be None or an int >= 0, got {seed!r}")
        self._seed = None if seed is None else int(seed)
        cfg = self.config
        seqs = np.random.SeedSequence(self._seed).spawn(len(self.behaviours) + 1)
        rngs = [np.random.default_rng(s) for s in seqs]
        self.strategies = [make_strategy(cfg.strategy_of(b), rng, k=cfg.k, epsilon=cfg.epsilon,
                                         min_prob=cfg.min_prob) for b, rng in zip(self.behaviours, rngs)]
        self._train_selector = MixedSelector(self.strategies)
        self._eval_selector = MixedSelector([s.greedy() for s in self.strategies])
        coord_strategy = make_strategy(cfg.coordinator_strategy, rngs[-1], k=cfg.coordinator_k,
                                       epsilon=cfg.epsilon, min_prob=cfg.min_prob)
        if cfg.coordinator == "fixed":
            self.coordinator = FixedPriorityCoordinator(self.behaviours, cfg, self.coord_discretiser)
        elif isinstance(getattr(self, "coordinator", None), LearnedCoordinator):
            self.coordinator.set_strategy(coord_strategy)  # keep what it learned
        else:
            self.coordinator = LearnedCoordinator(self.behaviours, cfg, self.coord_discretiser, self.n_tables,
                                                  coord_strategy)
        self._pending: tuple | None = None
        self._last: tuple | None = None

    # ------------------------------------------------------------------ protocol
    def train(self, mode: bool = True) -> None:
        """Training (explore with the strategies, learn) or evaluation (greedy, frozen)."""
        self.training = bool(mode)

    def reset(self, observations: Mapping[str, Any] | None = None,
              infos: Mapping[str, dict] | None = None) -> None:
        """Forget per-episode state (cached features, finished robots); the tables stay."""
        self._pending = None
        self._last = None
        self._finished: set[str] = set()

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> dict[str, int]:
        """One action per robot of ``observations`` that is still in its period."""
        names = self._live(observations, infos)
        if not names:
            return {}
        ctx = self._context_for(observations, names)
        behaviour, actions = self._select(ctx)
        self._last = (observations, ctx, behaviour)
        return dict(zip(names, actions.tolist()))

    def learn(self, observations: Mapping[str, Any], actions: Mapping[str, int], rewards: Mapping[str, float],
              next_observations: Mapping[str, Any], terminations: Mapping[str, bool],
              truncations: Mapping[str, bool], infos: Mapping[str, dict]) -> None:
        """One batched Q update for every robot that acted (a no-op in evaluation mode)."""
        names = list(actions)
        if not names:
            return
        last = self._last
        if last is not None and last[0] is observations and last[1].names == names:
            ctx, behaviour = last[1], last[2]
        else:  # act was not called on this dict: rebuild, and assume the coordinator's greedy choice
            ctx = self._context(observations, names)
            behaviour = self.coordinator.choose(ctx.coord_states, ctx.tables, False)
        acts = self._actions(actions, names)
        terms = self._reward_terms(infos, names)  # (n, 4)
        terminal = np.fromiter((bool(terminations.get(a, False)) for a in names), bool, len(names))
        done = terminal | np.fromiter((bool(truncations.get(a, False)) for a in names), bool, len(names))
        nxt = self._context(next_observations, names, fallback=observations)
        self._pending = (next_observations, nxt, done)
        self._finished.update(a for a, d in zip(names, done.tolist()) if d)
        if self.training:
            self._update(ctx, behaviour, acts, terms, nxt, terminal)

    # ------------------------------------------------------------------ inspection
    def behaviour_table(self, behaviour: str) -> np.ndarray:
        """The ``(n_tables, n_states, n_actions)`` view of ``behaviour``'s Q-values."""
        j = self.behaviours.index(behaviour)
        lo = int(self.offsets[j])
        return self.qtable.q[:, lo:lo + self.discretisers[j].n_states]

    def describe(self) -> str:
        """The state abstraction, one line per table."""
        lines = [d.describe() for d in self.discretisers]
        if self.coordinator.learns:
            lines.append(self.coord_discretiser.describe())
        return "\n".join(lines)

    def save(self, path: str | Path) -> None:
        """Write the tables (``.npz``) and a JSON of config, versions and shapes under directory ``path``."""
        from swarmpqa.learning.persistence import save_agent

        save_agent(self, path)

    def load(self, path: str | Path) -> None:
        """Read what :meth:`save` wrote; a corrupt or mismatched checkpoint raises ``ValueError``."""
        from swarmpqa.learning.persistence import load_agent

        load_agent(self, path)

    # ------------------------------------------------------------------ internals
    def _live(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None) -> list[str]:
        if infos is None:
            finished = getattr(self, "_finished", ())
            return [a for a in observations if a not in finished]
        return [a for a in observations if not self._period_over((infos.get(a) or {}).get("outcome"))]

    def _period_over(self, outcome: str | None) -> bool:
        if outcome is None:
            return False
        if outcome == "goal":
            return not self._lifelong
        if outcome == "collision":
            return self._crash_ends
        return True

    def _context_for(self, observations: Mapping[str, Any], names: list[str]) -> _Context:
        pending = self._pending
        if pending is not None and pending[0] is observations:
            ctx, done = pending[1], pending[2]
            if ctx.names == names:
                return ctx
            if [a for a, d in zip(ctx.names, done.tolist()) if not d] == names:
                return ctx.subset(~done)
        return self._context(observations, names)

    def _context(self, observations: Mapping[str, Any], names: list[str],
                 fallback: Mapping[str, Any] | None = None) -> _Context:
        try:
            idx = np.fromiter((self.agent_index[a] for a in names), np.int64, len(names))
        except KeyError as err:
            raise ValueError(f"unknown agent {err.args[0]!r}; this learner drives {self.agent_names[0]}.."
                             f"{self.agent_names[-1]}") from None
        x = stack_observations(observations, names, self.geometry.layout.size, fallback)
        f = self.extractor(x)
        n, nb = len(names), len(self.behaviours)
        states = np.empty((n, nb), np.int64)
        for j, d in enumerate(self.discretisers):
            states[:, j] = d(f)
        states += self.offsets
        prior_idx = None
        if self._train_selector.uses_prior or self._eval_selector.uses_prior:
            prior_idx = np.empty((n, nb), np.int64)
            for j, b in enumerate(self.behaviours):
                t = self.prior_tables[j]
                if b == "static":
                    rows = t.index(f.static_alpha, f.static_clear)
                elif b == "goal":
                    rows = t.index(f.goal_bearing)
                elif f.dynamic_alpha is not None:
                    rows = t.index(f.dynamic_alpha, f.dynamic_clear)
                else:
                    rows = np.full(n, t.n_bins)  # no dynamic prior wanted: the "clear" row
                prior_idx[:, j] = rows + self._prior_offsets[j]
        levels = self.coord_discretiser.levels(f)
        coord_states = self.coord_discretiser(f, levels)
        tables = np.zeros(n, np.int64) if self.config.shared_table else idx
        return _Context(names, tables, tables * self.qtable.n_states, states, prior_idx, levels, coord_states,
                        observations)

    def _choose_behaviour(self, ctx: _Context) -> np.ndarray:
        if self.subtask is not None:
            if self.subtask == "goal":
                return np.full(len(ctx.names), self.behaviours.index("goal"), np.int64)
            allowed = frozenset((self.subtask, "goal"))
            return FixedPriorityCoordinator.choose_from_levels(self.coordinator, *ctx.levels, allowed=allowed)
        return self.coordinator.choose(ctx.coord_states, ctx.tables, self.training)

    def _select(self, ctx: _Context) -> tuple[np.ndarray, np.ndarray]:
        behaviour = self._choose_behaviour(ctx)
        n = len(behaviour)
        rows = np.arange(n)
        state = ctx.states[rows, behaviour]
        q = self.qtable._q_rows[ctx.base + state]
        selector = self._train_selector if self.training else self._eval_selector
        prior = self._prior_rows[ctx.prior_idx[rows, behaviour]] if selector.uses_prior else None
        return behaviour, selector.select(behaviour, q, prior)

    def _learning_columns(self, behaviour: np.ndarray) -> np.ndarray | None:
        """Which behaviours learn from this step: None = all columns (off-policy), else per-row column."""
        if self.subtask is not None:
            return np.full(len(behaviour), self.behaviours.index(self.subtask), np.int64)
        frozen = self.pretrained and not self.config.coordination_trains_behaviours
        if frozen:
            return np.empty(0, np.int64)
        return None if self.config.off_policy else behaviour

    def _update(self, ctx: _Context, behaviour: np.ndarray, acts: np.ndarray, terms: np.ndarray,
                nxt: _Context, terminal: np.ndarray) -> None:
        cols = self._learning_columns(behaviour)
        unique = not self.config.shared_table
        q = self.qtable
        if cols is None:  # every behaviour, one (n * B) batch
            rows = (ctx.base[:, None] + ctx.states).ravel()
            next_rows = (nxt.base[:, None] + nxt.states).ravel()
            r = terms[:, self._term_cols].ravel()
            a = np.repeat(acts, len(self.behaviours))
            term = np.repeat(terminal, len(self.behaviours))
        elif len(cols):
            k = np.arange(len(cols))
            rows = ctx.base + ctx.states[k, cols]
            next_rows = nxt.base + nxt.states[k, cols]
            r = terms[k, self._term_cols[cols]]
            a, term = acts, terminal
        else:
            rows = None
        if rows is not None:
            q.apply(rows * q.n_actions + a, q.targets(r, next_rows, term), unique)
        if self.coordinator.learns and self.subtask is None:
            self.coordinator.learn(ctx.tables, ctx.coord_states, behaviour, terms @ self._coord_w,
                                   nxt.coord_states, terminal, unique)

    def _actions(self, actions: Mapping[str, int], names: list[str]) -> np.ndarray:
        try:
            acts = np.fromiter((int(actions[a]) for a in names), np.int64, len(names))
        except (TypeError, ValueError) as err:
            raise ValueError(f"actions must be ints in [0, {self.n_actions}): {err}") from None
        if ((acts < 0) | (acts >= self.n_actions)).any():
            bad = [a for a, v in zip(names, acts.tolist()) if not 0 <= v < self.n_actions]
            raise ValueError(f"actions of agents {bad} are outside [0, {self.n_actions})")
        return acts

    @staticmethod
    def _reward_terms(infos: Mapping[str, dict], names: list[str]) -> np.ndarray:
        try:
            rows = [(rt["static"], rt["dynamic"], rt["goal"], rt["task"])
                    for rt in (infos[a]["reward_terms"] for a in names)]
        except (KeyError, TypeError) as err:
            raise ValueError(f"learn needs infos[agent]['reward_terms'] with the terms {TERMS} for every "
                             f"agent that acted (missing {err})") from None
        return np.asarray(rows, dtype=float)


# ---------------------------------------------------------------------- factories
def _env_parts(env: Any) -> tuple[SwarmConfig, list[str]]:
    base = getattr(env, "unwrapped", env)
    config = getattr(base, "config", None)
    if not isinstance(config, SwarmConfig):
        raise ValueError(f"env {type(env).__name__} has no SwarmConfig (expected a swarmpqa SwarmEnv)")
    return config, list(base.possible_agents)


def make_layered(env: Any, seed: int | None = None, strategy: str = "pqa", coordinator: str = "learned",
                 config: LayeredQConfig | None = None, **options: Any) -> LayeredQAgent:
    """A :class:`LayeredQAgent` for ``env``: ``strategy`` a preset of :mod:`swarmpqa.learning.config`
    (random, boltzmann, pqa, epsilon_greedy, greedy, pqa_all), ``coordinator`` learned or fixed,
    ``options`` any :class:`LayeredQConfig` field (``shared_table=True``, ``k=20``, ...)."""
    env_config, agents = _env_parts(env)
    return LayeredQAgent(env_config, agents, make_config(config, strategy, coordinator, **options), seed)


def make_layered_pqa(env: Any, seed: int | None = None, **options: Any) -> LayeredQAgent:
    """The paper's method: PQA in static avoidance (``make_layered(strategy="pqa")``)."""
    options.setdefault("strategy", "pqa")
    return make_layered(env, seed=seed, **options)


def make_layered_ra(env: Any, seed: int | None = None, **options: Any) -> LayeredQAgent:
    """The paper's baseline RA: uniform random selection in static avoidance (``strategy="random"``)."""
    options.setdefault("strategy", "random")
    return make_layered(env, seed=seed, **options)
