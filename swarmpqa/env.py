"""The swarm world as a PettingZoo ``ParallelEnv``.

## Description
N circular robots in a 600 x 400 arena with static obstacles each try to reach their own goal. Every
moving obstacle a robot meets is another (learning) robot. This is the world of Li, Li & Zhang (2006)
"Q-learning based method of adaptive path planning for mobile robot", made multi-robot.

## Action space
``Discrete(6)`` per agent: turn by 0, -20, -40, +20, +40 or -180 degrees relative to the current
heading (positive = left), then move ``robot.step_length`` forward through pymunk sub-steps.

## Observation space
A flat ``float32`` ``Box`` per agent with the named layout of :class:`swarmpqa.layout.ObsLayout`
(``env.obs_layout.split(obs)``): 7 sonar ranges and what each ray hit, heading, speed, goal bearing and
distance, the k nearest robots' relative position and velocity with a mask.

## Rewards
Named terms in ``infos[agent]["reward_terms"]`` (see :mod:`swarmpqa.rewards`): ``static`` (the paper's
eq. 1), ``dynamic``, ``goal``, ``task``; the scalar reward is their ``rewards.weights`` mix.

## Episode end
A robot's *period* ends at its goal (terminated; in lifelong mode it gets a new goal instead), at a
contact with a wall, obstacle or robot (terminated when ``crash_ends_period``), or when the episode
reaches ``max_steps`` (truncated). Finished robots leave ``env.agents`` and the physics world; on that
step ``infos[agent]["metrics"]`` holds the period's metrics (:mod:`swarmpqa.metrics`).

## Arguments
``SwarmEnv(config=None, render_mode=None, scenario=None, reward_terms=None, sensor_model=None)``:
a :class:`~swarmpqa.config.SwarmConfig` and optional components replacing the defaults (a scenario
generator, a reward-terms object, a sensor model). ``trajectory_steps`` (0, the default: none) is how
many recent steps of robot positions ``env.trajectory`` keeps (a bounded buffer, for
:func:`swarmpqa.render.plot_episode`); episode runners that need whole paths record them themselves.
``parallel_env(**flat_options)`` maps flat options
(``n_agents=8, obstacle_density=0.2, scenario="doorway"``) onto the config. The world's rules live in
:class:`swarmpqa.worlds.WorldBatch` (``env.batch``, a batch of one world), the code that
:func:`swarmpqa.vector_env` runs on many worlds at once.

``reset(seed=None, options=None)`` options: ``keep_map`` (keep the obstacles, redraw starts and goals),
``start_distance`` (start about this far from the goal: the paper's curriculum), ``starts``, ``goals``
((n, 2) arrays) and ``headings`` ((n,)); checked as :mod:`swarmpqa.reset_options` says (inside the
arena, off obstacles, starts not overlapping) before anything changes. An unknown key is a ``ValueError``
(a misspelt option must not be ignored); ``unknown_reset_options="warn"`` ignores it with a warning instead,
for callers that pass options of their own (PettingZoo's ``parallel_api_test`` resets with
``options={"options": 1}``).

## Version history
* v0: initial release.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from swarmpqa import validation as check
from swarmpqa.codes import OUTCOMES
from swarmpqa.config import SwarmConfig, config_from_kwargs
from swarmpqa.layout import ObsLayout
from swarmpqa.reset_options import UNKNOWN_KEYS, parse_reset_options
from swarmpqa.rewards import RewardTerms
from swarmpqa.scenarios import Scenario
from swarmpqa.sensors import SonarModel
from swarmpqa.worlds import WorldBatch, components

_INT_TYPES = {int, np.int64, np.int32, np.int16, np.int8, np.uint8, np.uint16, np.uint32, np.uint64}


def _batch_view(name: str, doc: str) -> property:
    """A read-only property that is the single world's batch attribute ``name`` (the env is one world of
    :class:`~swarmpqa.worlds.WorldBatch`)."""
    return property(lambda self: getattr(self.batch, name), doc=doc)


class SwarmEnv(ParallelEnv):
    """Multi-robot adaptive path planning among static obstacles (see the module docstring)."""

    metadata = {"name": "swarmpqa_v0", "render_modes": ["human", "rgb_array"], "render_fps": 20,
                "is_parallelizable": True}

    def __init__(self, config: SwarmConfig | None = None, render_mode: str | None = None,
                 scenario: Scenario | None = None, reward_terms: RewardTerms | None = None,
                 sensor_model: SonarModel | None = None, trajectory_steps: int = 0,
                 unknown_reset_options: str = "raise") -> None:
        self.unknown_reset_options = check.choice(unknown_reset_options, "unknown_reset_options", UNKNOWN_KEYS)
        self.trajectory_steps = check.integer(trajectory_steps, "trajectory_steps", lo=0, hi=10**7)
        self.trajectory: deque[np.ndarray] = deque(maxlen=self.trajectory_steps + 1)
        self.config = config if config is not None else SwarmConfig()
        if not isinstance(self.config, SwarmConfig):
            raise ValueError(f"config must be a SwarmConfig, got {type(self.config).__name__}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.scenario, self.reward_terms, self.sensor_model = components(self.config, scenario, reward_terms,
                                                                         sensor_model)
        n = self.config.scenario.n_agents
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.obs_layout = ObsLayout.from_config(self.config)
        lo, hi = self.obs_layout.bounds()
        self._n_actions = len(self.config.robot.turn_angles)
        self._observation_spaces = {a: spaces.Box(lo, hi, dtype=np.float32) for a in self.possible_agents}
        self._action_spaces = {a: spaces.Discrete(self._n_actions) for a in self.possible_agents}
        self.agents: list[str] = []
        # the world's rules live in a batch of one world (the vector env runs the same code on many)
        self.batch = WorldBatch(self.config, 1, self.scenario, self.reward_terms, self.sensor_model)
        self._viewer = None

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        self._check_agent(agent)
        return self._action_spaces[agent]

    def _check_agent(self, agent: Any) -> None:
        if agent not in self.agent_index:
            raise ValueError(f"unknown agent {agent!r}; possible agents are robot_0..robot_"
                             f"{len(self.possible_agents) - 1}")

    # ------------------------------------------------------------------ state accessors
    @property
    def world(self):
        """The :class:`~swarmpqa.world.physics.PhysicsWorld` of the current episode (None before reset)."""
        return self.batch.worlds[0]

    @property
    def free(self):
        """The :class:`~swarmpqa.world.freespace.FreeSpace` of the current map."""
        return self.batch.free[0]

    @property
    def geometry(self):
        """The :class:`~swarmpqa.sensors.StaticGeometry` of the current map."""
        return self.batch.geometry[0]

    positions = _batch_view("positions", "(n, 2) robot centres, world units.")
    headings = _batch_view("headings", "(n,) robot headings, radians.")
    goals = _batch_view("goals", "(n, 2) the robots' goals.")
    velocities = _batch_view("velocities", "(n, 2) the robots' velocities of the last step.")
    tracker = _batch_view("tracker", "The episode's contact and outcome tracker.")

    @property
    def num_steps(self) -> int:
        return int(self.batch.num_steps[0])

    @property
    def _clear(self) -> bool:
        return bool(self.batch.clear[0])

    @property
    def active(self) -> np.ndarray:
        """(n,) bool: robot still in its period (in ``agents``)."""
        act = np.zeros(len(self.possible_agents), bool)
        act[[self.agent_index[a] for a in self.agents]] = True
        return act

    @property
    def occupancy(self) -> np.ndarray:
        from swarmpqa.world.geometry import Grid, occupancy

        return occupancy(self.world.obstacles, Grid.for_world(self.config.world))

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None, options: Mapping[str, Any] | None = None):
        # every option is checked before anything changes; what needs the map is checked on the map this
        # reset uses, and a rejected reset puts the generator back (see swarmpqa.reset_options)
        opts = parse_reset_options(options, self.config, self.unknown_reset_options)
        if seed is not None and (not check.is_integer(seed) or seed < 0):
            raise ValueError(f"seed must be None or an int >= 0, got {seed!r}")
        self.batch.reset_world(0, opts, None if seed is None else np.random.default_rng(int(seed)))
        self.agents = list(self.possible_agents)
        self._idx_for = None
        self.trajectory.clear()
        if self.trajectory_steps:
            self.trajectory.append(self.positions.copy())
        obs = self.batch.observe_reset(np.zeros(1, np.int64))
        infos = {a: {"reward_terms": dict.fromkeys(self.reward_terms.names, 0.0), "events": [],
                     "outcome": None} for a in self.agents}
        return {a: obs[i] for i, a in enumerate(self.agents)}, infos

    @property
    def _rng(self) -> np.random.Generator:
        return self.batch.rngs[0]

    # ------------------------------------------------------------------ step
    def _validate(self, actions: Mapping[str, Any]) -> np.ndarray:
        """The actions of ``self.agents`` as an int array; ``ValueError`` naming the agent otherwise."""
        if type(actions) is not dict and not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict agent -> int, got {type(actions).__name__}")
        agents = self.agents
        if len(actions) == len(agents):
            try:
                vals = [actions[a] for a in agents]
            except KeyError:
                vals = None
            # fast path: plain ints in range (bools, floats and the rest take the checked path below)
            if vals is not None and agents and {type(v) for v in vals} <= _INT_TYPES \
                    and 0 <= min(vals) and max(vals) < self._n_actions:
                return np.array(vals, dtype=np.int64)
        for a in actions:
            self._check_agent(a)
            if a not in agents:
                raise ValueError(f"agent {a!r} is not live (finished its period); act only for env.agents")
        out = np.empty(len(agents), dtype=np.int64)
        n_actions = self._n_actions
        for k, a in enumerate(agents):
            if a not in actions:
                raise ValueError(f"no action for live agent {a!r}")
            v = actions[a]
            if isinstance(v, np.ndarray) and v.shape in ((), (1,)):
                v = v.reshape(()).item() if np.issubdtype(v.dtype, np.integer) else v
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"action for agent {a!r} must be an int in [0, {n_actions}), got {v!r} "
                                 f"({type(v).__name__})")
            if not 0 <= int(v) < n_actions:
                raise ValueError(f"action for agent {a!r} must be in [0, {n_actions}), got {int(v)}")
            out[k] = int(v)
        return out

    def step(self, actions: Mapping[str, Any]):
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        acts = self._validate(actions)  # raises before any state changes
        agents = self.agents
        if not agents:  # nothing live (wrappers such as SuperSuit's black death still step once)
            return {}, {}, {}, {}, {}
        if self._idx_for is not agents:
            self._idx = np.array([self.agent_index[a] for a in agents], dtype=np.int64)
            self._idx_for = agents
        rows = self.batch.step(self._idx, acts, metrics=True)
        out = self._dicts(agents, rows)
        if rows.ends and rows.period_end.any():  # ends: rows with an outcome (-1: not counted)
            done = (rows.terminated | rows.truncated).tolist()
            if any(done):
                self.agents = [a for a, d in zip(agents, done) if not d]
        if self.trajectory_steps:
            self.trajectory.append(self.positions.copy())
        if self.render_mode == "human":
            self.render()
        return out

    def _dicts(self, agents: list[str], rows) -> tuple[dict, ...]:
        """The PettingZoo dicts of one step's rows (see :class:`swarmpqa.worlds.StepRows`)."""
        names = self.reward_terms.names
        observations = dict(zip(agents, rows.obs))
        rewards = dict(zip(agents, rows.reward.tolist()))
        terminations = dict(zip(agents, rows.terminated.tolist()))
        truncations = dict(zip(agents, rows.truncated.tolist()))
        infos = {a: {"reward_terms": dict(zip(names, row)), "events": [], "outcome": None}
                 for a, row in zip(agents, rows.terms.tolist())}
        got = rows.contacts.get(0) if len(rows.pairs) else None
        if got is not None:
            for i in got.by_robot:
                a = self.possible_agents[i]
                if a in infos:
                    infos[a]["events"] = got.events(i)
        for k in (np.flatnonzero(rows.outcome).tolist() if rows.ends and rows.outcome.any() else ()):
            info = infos[agents[k]]
            info["outcome"] = OUTCOMES[rows.outcome[k] - 1]
            if k in rows.metrics:
                info["metrics"] = rows.metrics[k]
        return observations, rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            return None
        from swarmpqa import render as _render

        frame = _render.frame(self)
        if self.render_mode == "human":
            self._viewer = _render.show(frame, self._viewer)
            return None
        return frame

    def close(self) -> None:
        if self._viewer is not None:
            from swarmpqa import render as _render

            _render.close(self._viewer)
            self._viewer = None


def parallel_env(render_mode: str | None = None, trajectory_steps: int = 0, unknown_reset_options: str = "raise",
                 **options: Any) -> SwarmEnv:
    """A :class:`SwarmEnv` from flat options (``n_agents=8, obstacle_density=0.1, scenario="random"``)."""
    return SwarmEnv(config_from_kwargs(**options), render_mode=render_mode, trajectory_steps=trajectory_steps,
                    unknown_reset_options=unknown_reset_options)


def aec_env(**options: Any):
    """The AEC version (PettingZoo's ``parallel_to_aec`` wrapper) for AEC-only libraries."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(**options))
