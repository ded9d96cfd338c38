"""The layered Q-learner for a whole swarm (:class:`LayeredQAgent`) and its factories.

Each robot runs the paper's layered architecture (its Figs. 1-2): three basic behaviours -- static
avoidance, dynamic avoidance, goal approach -- each a tabular Q-learner on its own state abstraction and
its own reward term, and a coordinator that picks which behaviour acts. All robots are served at once:
one ``(n, D)`` observation array per step, and a step of three compiled kernel calls -- context (features,
states, allowed actions, applicable behaviours), selection, update (:mod:`swarmpqa.learning.compiled`).
The tables of all behaviours live in one :class:`~swarmpqa.learning.qtable.QTable` (behaviour ``j`` owns
the state range ``[offset_j, offset_j + n_states_j)``), shared by the swarm (``shared_table``) or one per
robot.

Who owns which rule's parameters: the update :class:`~swarmpqa.learning.qtable.QTable` (behaviours and
coordinator alike), the selection :mod:`~swarmpqa.learning.strategies` (through
:class:`~swarmpqa.learning.behaviours.BehaviourLayer` and the coordinator), the allowed actions
:mod:`~swarmpqa.learning.actions`, the states :mod:`~swarmpqa.learning.discretize`; each hands the kernels a
record of its own, and this module only wires them for one step.

Usage: ``agent = make_layered_pqa(env, seed=0)``, then the :class:`swarmpqa.policy.Policy` protocol's loop
(``reset`` once per episode, then ``act``, ``env.step``, ``learn`` until ``env.agents`` is empty; the loop
is shown in :mod:`swarmpqa.policy`).

``act`` answers only for robots still in their period (it skips robots whose ``infos`` outcome ended the
period, or, without infos, those ``learn`` saw terminate), so the swarm may shrink as robots finish.
``learn`` takes the reward terms from ``infos[a]["reward_terms"]``; terminated robots get a terminal
update (no bootstrap), truncated ones bootstrap. The features of ``next_observations`` are kept for the
next ``act`` when it is called with that same dict, so each observation is processed once.

Generators: one for the behaviours' training draws, one for the coordinator's, one for everything an
evaluation draws (greedy ties, frozen stochastic draws), all spawned from ``seed``; evaluating a learner
therefore never changes what its next training step draws.
"""

from __future__ import annotations

import operator
from collections.abc import Mapping, Sequence
from itertools import chain, repeat
from pathlib import Path
from typing import Any

import numpy as np

from swarmpqa.config import SwarmConfig
from swarmpqa.learning.actions import ActionRules
from swarmpqa.learning.arrays import ArrayInterface
from swarmpqa.learning.behaviours import TERMS, BehaviourLayer
from swarmpqa.learning.compiled import CompiledStep, StepContext
from swarmpqa.learning.config import LayeredQConfig, make_config
from swarmpqa.learning.coordinators import FixedPriorityCoordinator, LearnedCoordinator
from swarmpqa.learning.discretize import CoordinatorDiscretiser, StateEncoder
from swarmpqa.learning.features import FeatureExtractor, SensorGeometry, stack_observations
from swarmpqa.learning.strategies import make_strategy


class LayeredQAgent(ArrayInterface):
    """Layered tabular Q-learning with PQA (or another strategy) for every robot of a swarm.

    ``env_config`` is the env's :class:`~swarmpqa.config.SwarmConfig` (sensor geometry and actions),
    ``agents`` the env's ``possible_agents`` (fixed order: robot i owns table i unless the table is
    shared), ``config`` the learner's :class:`~swarmpqa.learning.config.LayeredQConfig`, ``seed`` seeds
    every generator.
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
        self.behaviours = cfg.behaviours
        self.n_tables = 1 if cfg.shared_table else len(agents)
        self.extractor = FeatureExtractor(self.geometry, cfg.dynamic_neighbors, cfg.predict_steps,
                                          "dynamic" in self.behaviours, np.radians(cfg.danger_cone_deg))
        self.layer = BehaviourLayer(cfg, self.geometry, self.n_tables, self.extractor.columns)
        self.rules = ActionRules(cfg, self.geometry, self.extractor.columns)
        self.qtable = self.layer.qtable
        self.discretisers = self.layer.discretisers
        self.n_actions = self.layer.n_actions
        self.coord_discretiser = CoordinatorDiscretiser(cfg)
        # one encoder: behaviour states (offset into the shared table), coordinator state, prior rows
        nb = len(self.behaviours)
        self.encoder = StateEncoder(self.discretisers + [self.coord_discretiser] + self.layer.prior_indexers,
                                    [*self.layer.offsets.tolist()] + [0] * (nb + 1), self.extractor.columns)
        weights = dict(cfg.coordinator_reward)
        self.coordinator_weights = np.array([weights.get(t, 0.0) for t in TERMS])  # (T,) the coordinator's reward
        self._tables_of: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}  # (tables, base) per names
        self.training = True
        self.subtask: str | None = None  # set by two-phase pre-training (swarmpqa.learning.training)
        self.pretrained = False
        self.probe: Any = None  # a swarmpqa.learning.diagnostics.Probe records every step when set
        self._lifelong = env_config.scenario.lifelong
        self._crash_ends = env_config.crash_ends_period
        self.coordinator: FixedPriorityCoordinator | None = None
        self.seed(seed)
        self.reset()
        # the step: compiled kernel calls (their numpy oracle lives in the tests)
        self.compiled = CompiledStep(self)

    def seed(self, seed: int | None) -> None:
        """Reseed the generators: behaviours' training draws, coordinator's, evaluation draws."""
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                                 or seed < 0):
            raise ValueError(f"seed must be None or an int >= 0, got {seed!r}")
        self._seed = None if seed is None else int(seed)
        cfg = self.config
        seqs = np.random.SeedSequence(self._seed).spawn(3)
        behaviour_rng, coord_rng, eval_rng = (np.random.default_rng(s) for s in seqs)
        self.eval_rng = eval_rng
        self.layer.set_generators(behaviour_rng, eval_rng)
        self.strategies = self.layer.strategies
        coord_strategy = make_strategy(cfg.coordinator_strategy, coord_rng, k=cfg.coordinator_k,
                                       epsilon=cfg.epsilon, min_prob=cfg.min_prob)
        if cfg.coordinator == "fixed":
            self.coordinator = FixedPriorityCoordinator(self.behaviours, cfg, self.coord_discretiser)
        elif isinstance(self.coordinator, LearnedCoordinator):
            self.coordinator.set_strategy(coord_strategy, eval_rng)  # keep what it learned
        else:
            self.coordinator = LearnedCoordinator(self.behaviours, cfg, self.coord_discretiser, self.n_tables,
                                                  coord_strategy, eval_rng)
        self._pending: tuple | None = None
        self._last: tuple | None = None

    def generators(self) -> list[np.random.Generator]:
        """The agent's distinct generators in a fixed order (what a checkpoint saves)."""
        gens = [self.strategies[0].rng, self.eval_rng]
        if self.coordinator.learns:
            gens.append(self.coordinator.strategy.rng)
        return list({id(g): g for g in gens}.values())

    # ------------------------------------------------------------------ protocol
    def train(self, mode: bool = True) -> None:
        """Training (explore with the strategies, learn) or evaluation (frozen; greedy unless the config's
        ``evaluation`` is ``stochastic``)."""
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
        if self.probe is not None:
            self.probe.on_act(self, ctx, behaviour, actions)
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
            behaviour = self.coordinator.choose(ctx.states[:, len(self.behaviours)], ctx.tables, False,
                                                ctx.applicable)
        n = len(names)
        acts = self._actions(actions, names)
        terms = self._reward_terms(infos, names)  # (n, 4)
        terminal = np.fromiter(map(terminations.get, names, repeat(False)), bool, n)
        done = terminal | np.fromiter(map(truncations.get, names, repeat(False)), bool, n)
        nxt = self._context(next_observations, names, fallback=observations)
        live = names
        if done.any():
            live = [a for a, d in zip(names, done.tolist()) if not d]
            self._finished.update(a for a, d in zip(names, done.tolist()) if d)
        self._pending = (next_observations, nxt, done, live)
        if self.probe is not None:
            self.probe.on_learn(self, names, infos, done)
        if self.training:
            self._update(ctx, behaviour, acts, terms, nxt, terminal)

    # ------------------------------------------------------------------ inspection
    def behaviour_table(self, behaviour: str) -> np.ndarray:
        """The ``(n_tables, n_states, n_actions)`` view of ``behaviour``'s Q-values."""
        return self.layer.table(behaviour)

    def describe(self) -> str:
        """The state abstraction, one line per table."""
        lines = [d.describe() for d in self.discretisers]
        if self.coordinator.learns:
            lines.append(self.coord_discretiser.describe())
        return "\n".join(lines)

    def save(self, path: str | Path) -> None:
        """Write the tables, config, versions and generator states as one checkpoint under ``path``."""
        from swarmpqa.learning.persistence import save_agent

        save_agent(self, path)

    def load(self, path: str | Path) -> None:
        """Read what :meth:`save` wrote; a corrupt or mismatched checkpoint raises ``ValueError``."""
        from swarmpqa.learning.persistence import load_agent

        load_agent(self, path)

    # ------------------------------------------------------------------ internals
    def _live(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None) -> list[str]:
        pending = self._pending
        if pending is not None and pending[0] is observations and len(observations) == len(pending[1].names):
            return pending[3]  # learn saw who finished
        if infos is None:
            finished = self._finished
            return [a for a in observations if a not in finished] if finished else list(observations)
        return [a for a in observations if not self._period_over((infos.get(a) or {}).get("outcome"))]

    def _period_over(self, outcome: str | None) -> bool:
        if outcome is None:
            return False
        if outcome == "goal":
            return not self._lifelong
        if outcome == "collision":
            return self._crash_ends
        return True

    def _context_for(self, observations: Mapping[str, Any], names: list[str]) -> StepContext:
        pending = self._pending
        if pending is not None and pending[0] is observations:
            ctx, done, live = pending[1:]
            if names is ctx.names:
                return ctx
            if names is live:
                return ctx.subset(~done)
        return self._context(observations, names)

    def _context(self, observations: Mapping[str, Any], names: list[str],
                 fallback: Mapping[str, Any] | None = None) -> StepContext:
        key = tuple(names)
        got = self._tables_of.get(key)
        if got is None:
            try:
                idx = np.fromiter((self.agent_index[a] for a in names), np.int64, len(names))
            except KeyError as err:
                raise ValueError(f"unknown agent {err.args[0]!r}; this learner drives {self.agent_names[0]}.."
                                 f"{self.agent_names[-1]}") from None
            tables = np.zeros(len(names), np.int64) if self.config.shared_table else idx
            if len(self._tables_of) > 64:  # swarms shrink and regrow: keep the recent sets only
                self._tables_of.clear()
            got = self._tables_of[key] = (tables, tables * self.qtable.n_states)
        # the context kernel checks the values (NaN, inf) itself
        x = stack_observations(observations, names, self.geometry.layout.size, fallback, check_finite=False)
        return StepContext(names, got[0], got[1], *self.compiled.context(x, names))

    def _select(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        return self.compiled.select(self, ctx)

    def learning_columns(self, behaviour: np.ndarray) -> np.ndarray | None:
        """Which behaviours learn from this step: None = all columns (off-policy), else per-row column
        (an empty array: none)."""
        if self.subtask is not None:
            return np.full(len(behaviour), self.behaviours.index(self.subtask), np.int64)
        if self.pretrained and not self.config.coordination_trains_behaviours:
            return np.empty(0, np.int64)
        return None if self.config.off_policy else behaviour

    def _update(self, ctx: StepContext, behaviour: np.ndarray, acts: np.ndarray, terms: np.ndarray,
                nxt: StepContext, terminal: np.ndarray) -> None:
        self.compiled.update(self, ctx, behaviour, acts, terms, nxt, terminal)

    def _actions(self, actions: Mapping[str, int], names: list[str]) -> np.ndarray:
        try:
            values = list(map(actions.__getitem__, names))
            acts = np.fromiter(values, np.int64, len(names))
        except (TypeError, ValueError) as err:
            raise ValueError(f"actions must be ints in [0, {self.n_actions}): {err}") from None
        if min(values) < 0 or max(values) >= self.n_actions:
            bad = [a for a, v in zip(names, acts.tolist()) if not 0 <= v < self.n_actions]
            raise ValueError(f"actions of agents {bad} are outside [0, {self.n_actions})")
        return acts

    @staticmethod
    def _reward_terms(infos: Mapping[str, dict], names: list[str]) -> np.ndarray:
        try:
            flat = chain.from_iterable(map(_TERMS_OF, map(_REWARD_TERMS, map(infos.__getitem__, names))))
            return np.fromiter(flat, float, 4 * len(names)).reshape(len(names), 4)
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"learn needs infos[agent]['reward_terms'] with the terms {TERMS} for every "
                             f"agent that acted (missing {err})") from None


_REWARD_TERMS = operator.itemgetter("reward_terms")
_TERMS_OF = operator.itemgetter(*TERMS)


# ---------------------------------------------------------------------- factories
def _env_parts(env: Any) -> tuple[SwarmConfig, list[str]]:
    base = getattr(env, "unwrapped", env)
    config = getattr(base, "config", None)
    if not isinstance(config, SwarmConfig):
        raise ValueError(f"env {type(env).__name__} has no SwarmConfig (expected a swarmpqa SwarmEnv)")
    return config, list(base.possible_agents)


def make_layered(env: Any, seed: int | None = None, strategy: str = "pqa", coordinator: str | None = None,
                 config: LayeredQConfig | None = None, preset: str | None = None, **options: Any) -> LayeredQAgent:
    """A :class:`LayeredQAgent` for ``env``: ``strategy`` a name of ``swarmpqa.learning.config.STRATEGY_NAMES``
    (pqa, ra or random, boltzmann, epsilon_greedy, greedy, pqa_all, pqa_fixed, ra_fixed), ``coordinator``
    learned or fixed (default: the config's, learned, or fixed for a ``*_fixed`` strategy), ``preset``
    ``engineered`` (the default) or ``paper`` (the learner as published, ``LayeredQConfig.paper()``),
    ``options`` any :class:`LayeredQConfig` field (``shared_table=False``, ``k=20``, ...)."""
    env_config, agents = _env_parts(env)
    return LayeredQAgent(env_config, agents, make_config(config, strategy, coordinator, preset, **options), seed)


def make_layered_pqa(env: Any, seed: int | None = None, **options: Any) -> LayeredQAgent:
    """The paper's method: PQA in static avoidance (``make_layered(strategy="pqa")``)."""
    options.setdefault("strategy", "pqa")
    return make_layered(env, seed=seed, **options)


def make_layered_ra(env: Any, seed: int | None = None, **options: Any) -> LayeredQAgent:
    """The paper's baseline RA: uniform random selection in static avoidance (``strategy="random"``)."""
    options.setdefault("strategy", "random")
    return make_layered(env, seed=seed, **options)


def make_layered_prior(env: Any, seed: int | None = None, **options: Any) -> LayeredQAgent:
    """The untrained layered learner flying its priors alone: PQA's priors in every behaviour, each greedy
    choice among untried actions going to the prior's first-ranked action (``greedy_fallback="prior"``), the
    coordinator's to the fixed-priority rule; in evaluation mode from the start. What the learner would do
    without learning: the baseline that separates the prior from what learning adds."""
    options.setdefault("strategy", "pqa_all")
    options.setdefault("greedy_fallback", "prior")
    agent = make_layered(env, seed=seed, **options)
    agent.train(False)
    return agent
