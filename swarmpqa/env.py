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
(``n_agents=8, obstacle_density=0.2, scenario="doorway"``) onto the config.

``reset(seed=None, options=None)`` options: ``keep_map`` (keep the obstacles, redraw starts and goals),
``start_distance`` (start about this far from the goal: the paper's curriculum), ``starts``, ``goals``
((n, 2) arrays) and ``headings`` ((n,)); checked as :mod:`swarmpqa.reset_options` says (inside the
arena, off obstacles, starts not overlapping) before anything changes.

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

from swarmpqa import _kernels
from swarmpqa import validation as check
from swarmpqa.config import SwarmConfig, config_from_kwargs
from swarmpqa.layout import ObsLayout
from swarmpqa.metrics import PeriodTracker
from swarmpqa.reset_options import check_on_map, parse_reset_options
from swarmpqa.rewards import RewardTerms, StepOutcome
from swarmpqa.scenarios import Placement, Scenario, make_scenario
from swarmpqa.sensors import SonarModel, StaticGeometry
from swarmpqa.world.freespace import FreeSpace
from swarmpqa.world.physics import OBSTACLE, PARTNER_NAMES, ROBOT, WALL, PhysicsWorld

_INT_TYPES = {int, np.int64, np.int32, np.int16, np.int8, np.uint8, np.uint16, np.uint32, np.uint64}


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


class SwarmEnv(ParallelEnv):
    """Multi-robot adaptive path planning among static obstacles (see the module docstring)."""

    metadata = {"name": "swarmpqa_v0", "render_modes": ["human", "rgb_array"], "render_fps": 20,
                "is_parallelizable": True}

    def __init__(self, config: SwarmConfig | None = None, render_mode: str | None = None,
                 scenario: Scenario | None = None, reward_terms: RewardTerms | None = None,
                 sensor_model: SonarModel | None = None, trajectory_steps: int = 0) -> None:
        self.trajectory_steps = check.integer(trajectory_steps, "trajectory_steps", lo=0, hi=10**7)
        self.trajectory: deque[np.ndarray] = deque(maxlen=self.trajectory_steps + 1)
        self.config = config if config is not None else SwarmConfig()
        if not isinstance(self.config, SwarmConfig):
            raise ValueError(f"config must be a SwarmConfig, got {type(self.config).__name__}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.scenario = scenario if scenario is not None else make_scenario(self.config.scenario.name)
        self.reward_terms = reward_terms if reward_terms is not None else RewardTerms(self.config)
        self.sensor_model = sensor_model if sensor_model is not None else SonarModel(self.config)
        n = self.config.scenario.n_agents
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.obs_layout = ObsLayout.from_config(self.config)
        self._slices = self.obs_layout.slices
        lo, hi = self.obs_layout.bounds()
        self._obs_lo, self._obs_hi = lo, hi
        self._turns = np.asarray(self.config.robot.turn_angles)
        self._diag = float(np.hypot(self.config.world.width, self.config.world.height))
        self._observation_spaces = {a: spaces.Box(lo, hi, dtype=np.float32) for a in self.possible_agents}
        self._action_spaces = {a: spaces.Discrete(len(self._turns)) for a in self.possible_agents}
        self.agents: list[str] = []
        self.world: PhysicsWorld | None = None
        self.free: FreeSpace | None = None
        self._rng = np.random.default_rng()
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
    def positions(self) -> np.ndarray:
        return self.world.positions

    @property
    def headings(self) -> np.ndarray:
        return self.world.headings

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
        opts = parse_reset_options(options, self.config)
        if seed is not None and (not check.is_integer(seed) or seed < 0):
            raise ValueError(f"seed must be None or an int >= 0, got {seed!r}")
        keep = opts.keep_map and self.world is not None
        n = len(self.possible_agents)
        if keep:
            check_on_map(opts, self.world.obstacles, self.config, new_map=False)
        rng = np.random.default_rng(int(seed)) if seed is not None else self._rng
        saved = rng.bit_generator.state
        try:
            if keep:
                obstacles, free = self.world.obstacles, self.free
                placement = self.scenario.place(self.config, rng, free, opts.start_distance, opts.goals)
            else:
                obstacles, free, placement = self._new_map(rng, opts.start_distance, opts.goals)
                check_on_map(opts, obstacles, self.config, new_map=True)
        except BaseException:
            rng.bit_generator.state = saved
            raise
        self._rng = rng
        starts = placement.starts if opts.starts is None else opts.starts
        goals = placement.goals if opts.goals is None else opts.goals
        headings = placement.headings if opts.headings is None else opts.headings
        self.free = free
        self.world = PhysicsWorld(self.config, obstacles, starts, _wrap(headings))
        self.geometry = StaticGeometry(obstacles, self.config) if not keep else self.geometry
        self.goals = np.array(goals, float)
        self.velocities = np.zeros((n, 2))
        self.tracker = PeriodTracker(n, goal_radius=self.config.robot.goal_radius)
        self.tracker.begin(np.arange(n), starts, self.goals)
        self.agents = list(self.possible_agents)
        self._idx_for = None
        self.num_steps = 0
        self.trajectory.clear()
        if self.trajectory_steps:
            self.trajectory.append(self.world.positions.copy())
        idx = np.arange(n)
        readings = self.sensor_model.sense(self.geometry, self.world.positions, self.world.headings,
                                           self.world.in_space, idx)
        self._clear = self._can_glide(readings, readings.nb_dist - 2 * self.config.robot.radius)
        obs = self._observe(idx, readings, np.zeros(n))
        infos = {a: {"reward_terms": dict.fromkeys(self.reward_terms.names, 0.0), "events": [],
                     "outcome": None} for a in self.agents}
        return {a: obs[i] for i, a in enumerate(self.agents)}, infos

    def _new_map(self, rng: np.random.Generator, start_distance: float | None, goals: np.ndarray | None = None
                 ) -> tuple[list, FreeSpace, Placement]:
        last: Exception | None = None
        for _ in range(20):  # structured scenarios redraw clutter that blocked a start or goal
            obstacles = self.scenario.obstacles(self.config, rng)
            free = FreeSpace(self.config, obstacles)
            try:
                return obstacles, free, self.scenario.place(self.config, rng, free, start_distance, goals)
            except ValueError as err:
                last = err
        raise ValueError(f"could not build a map with reachable starts and goals: {last}")

    # ------------------------------------------------------------------ step
    def _validate(self, actions: Mapping[str, Any]) -> np.ndarray:
        """The actions of ``self.agents`` as an int array; ``ValueError`` naming the agent otherwise."""
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict agent -> int, got {type(actions).__name__}")
        agents = self.agents
        if len(actions) == len(agents):
            try:
                vals = [actions[a] for a in agents]
            except KeyError:
                vals = None
            # fast path: plain ints in range (bools, floats and the rest take the checked path below)
            if vals is not None and agents and {type(v) for v in vals} <= _INT_TYPES \
                    and 0 <= min(vals) and max(vals) < len(self._turns):
                return np.array(vals, dtype=np.int64)
        for a in actions:
            self._check_agent(a)
            if a not in agents:
                raise ValueError(f"agent {a!r} is not live (finished its period); act only for env.agents")
        out = np.empty(len(agents), dtype=np.int64)
        n_actions = len(self._turns)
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
        idx = self._idx
        world, cfg = self.world, self.config
        before = world.positions[idx]  # fancy indexing copies
        turned = _wrap(world.headings[idx] + self._turns[acts])
        # nothing within reach of any robot: the solver would find no contact, so skip it
        contacts = world.glide(idx, turned) if self._clear else world.step(idx, turned)
        m = len(idx)
        moved, dist_before, dist_after = np.empty(m), np.empty(m), np.empty(m)
        arrived = np.empty(m, bool)
        _kernels.motion(idx, before, world.positions, self.goals, cfg.robot.goal_radius, self.velocities, moved,
                        dist_before, dist_after, arrived, self.tracker.steps, self.tracker.path_length)
        self.num_steps += 1

        hit_static = np.zeros(m, bool)
        hit_robot = np.zeros(m, bool)
        first_partner: dict[int, str] = {}
        if contacts.by_robot:
            row = {i: k for k, i in enumerate(idx.tolist())}
            for i, got in contacts.by_robot.items():
                k = row.get(i)
                if k is None:
                    continue
                kinds = {kind for kind, _ in got}
                hit_static[k] = bool(kinds & {WALL, OBSTACLE})
                hit_robot[k] = ROBOT in kinds
                first_partner[k] = PARTNER_NAMES[min(got)[0]]
        readings = self.sensor_model.sense(self.geometry, world.positions, world.headings, world.in_space, idx)
        gaps = readings.nb_dist - 2 * cfg.robot.radius
        self._clear = self._can_glide(readings, gaps)
        terms = self.reward_terms(StepOutcome(readings.ranges, readings.kinds, gaps, hit_static, hit_robot,
                                              arrived, dist_before, dist_after))
        scalar = self.reward_terms.scalar(terms)
        if gaps.shape[1]:  # steps and path length were counted by the motion kernel
            self.tracker.record_separation(idx, gaps[:, 0])
        obs = self._observe(idx, readings, moved)

        crashed = hit_static | hit_robot
        lifelong = cfg.scenario.lifelong
        term = (arrived & (not lifelong)) | (crashed & cfg.crash_ends_period)
        trunc = ~term if self.num_steps >= cfg.max_steps else np.zeros(m, bool)
        names = self.reward_terms.names
        term_l, trunc_l = term.tolist(), trunc.tolist()
        observations = dict(zip(agents, obs))
        rewards = dict(zip(agents, scalar.tolist()))
        terminations = dict(zip(agents, term_l))
        truncations = dict(zip(agents, trunc_l))
        infos = {a: {"reward_terms": dict(zip(names, row)), "events": [], "outcome": None}
                 for a, row in zip(agents, terms.tolist())}
        for i in contacts.by_robot:
            a = self.possible_agents[i]
            if a in infos:
                infos[a]["events"] = contacts.events(i)
        ended = False
        for k in np.flatnonzero(arrived | crashed | trunc).tolist():
            ended = True
            a, i = agents[k], int(idx[k])
            outcome = "goal" if arrived[k] else "collision" if crashed[k] else "timeout"
            infos[a]["outcome"] = outcome
            if term_l[k] or trunc_l[k] or (outcome == "goal" and lifelong):
                infos[a]["metrics"] = self.tracker.finish(i, outcome, first_partner.get(k), self.free)
            if term_l[k] or trunc_l[k]:
                world.remove(i)
            elif lifelong and arrived[k]:
                self._new_goal(i)
        if ended and (term | trunc).any():
            self.agents = [a for k, a in enumerate(agents) if not (term_l[k] or trunc_l[k])]
        if self.trajectory_steps:
            self.trajectory.append(world.positions.copy())
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _can_glide(self, readings, gaps: np.ndarray) -> bool:
        """Whether the next step provably touches nothing (see :meth:`PhysicsWorld.glide`)."""
        if readings.clearance is None or not len(gaps) or gaps.shape[1] == 0:
            return False
        step = self.config.robot.step_length
        return bool(readings.clearance.min() > step + 0.5 and gaps[:, 0].min() > 2 * step + 0.5)

    def _new_goal(self, i: int) -> None:
        cand = self.free.cell_centers(self.free.main_placeable())
        d = np.linalg.norm(cand - self.world.positions[i], axis=1)
        pool = np.flatnonzero(d >= self.config.scenario.min_start_goal_distance)
        if not len(pool):
            pool = np.arange(len(cand))
        self.goals[i] = cand[pool[int(self._rng.integers(len(pool)))]]
        self.tracker.begin(np.array([i]), self.world.positions[i][None], self.goals[i][None])

    # ------------------------------------------------------------------ observations
    def _observe(self, idx: np.ndarray, readings, moved: np.ndarray) -> np.ndarray:
        """The (m, D) float32 observations of robots ``idx`` (layout: :mod:`swarmpqa.layout`)."""
        cfg = self.config
        sl = self._slices
        obs = np.empty((len(idx), self.obs_layout.size), np.float32)
        _kernels.assemble_obs(
            idx, self.world.positions, self.world.headings, self.velocities, self.goals, readings.ranges,
            readings.kinds, readings.nb_index, np.asarray(moved, float), cfg.sensors.max_range,
            cfg.robot.step_length, cfg.sensors.neighbor_range, self._diag, sl["hit_kind"].start,
            sl["heading"].start, sl["speed"].start, sl["goal"].start, sl["neighbors"].start,
            sl["neighbor_mask"].start, self._obs_lo, self._obs_hi, obs)
        return obs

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


def parallel_env(render_mode: str | None = None, trajectory_steps: int = 0, **options: Any) -> SwarmEnv:
    """A :class:`SwarmEnv` from flat options (``n_agents=8, obstacle_density=0.1, scenario="random"``)."""
    return SwarmEnv(config_from_kwargs(**options), render_mode=render_mode, trajectory_steps=trajectory_steps)


def aec_env(**options: Any):
    """The AEC version (PettingZoo's ``parallel_to_aec`` wrapper) for AEC-only libraries."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(**options))
