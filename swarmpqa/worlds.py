"""The rules of the swarm world for a batch of independent worlds, on flat arrays.

:class:`WorldBatch` owns everything that happens in a world: building a map and placing the robots
(:meth:`~WorldBatch.reset_world`), one control step of every live robot (:meth:`~WorldBatch.step`:
physics, contacts, sensing, reward terms, period ends) and the observations. Both front ends are thin
views on it: :class:`swarmpqa.env.SwarmEnv` (PettingZoo dicts) is a batch of one world, and
:class:`swarmpqa.vector.SwarmVectorEnv` (arrays) a batch of many, so world ``w`` of a batch follows
exactly the trajectory of a single env with the same generator and actions.

Robots are *slots* of flat arrays: slot ``s`` is robot ``s % n`` of world ``s // n`` (``n`` robots per
world), so the compiled kernels (sensing, motion bookkeeping, reward terms, observation assembly) run
once per step over all robots of all worlds. Physics stays one pymunk space per world; one compiled call
steps them all (:mod:`swarmpqa.world._solver`), worlds in which nothing can touch on the contact-free
fast path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from swarmpqa import _fused_step, _kernels, _step_kernels
from swarmpqa._records import plain
from swarmpqa.codes import (
    OUTCOME_COLLISION,
    OUTCOME_GOAL,
    OUTCOME_TIMEOUT,
    OUTCOMES,
    PARTNER_NAMES,
)
from swarmpqa.config import SwarmConfig
from swarmpqa.layout import ObsLayout
from swarmpqa.metrics import PeriodTracker
from swarmpqa.reset_options import ResetOptions, check_on_map
from swarmpqa.rewards import RewardTerms, StepOutcome
from swarmpqa.scenarios import Placement, Scenario, make_scenario
from swarmpqa.sensors import GeometryBank, Readings, SonarModel, StaticGeometry
from swarmpqa.world import _solver
from swarmpqa.world.freespace import FreeSpace, FreeSpaces
from swarmpqa.world.physics import MAX_SETTLE, SETTLE_TOLERANCE, Contacts, PhysicsWorld


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped into ``[-pi, pi)``."""
    return (a + np.pi) % (2 * np.pi) - np.pi


@dataclass
class StepRows:
    """What one step did, one row per robot that acted (rows in ascending slot order)."""

    slots: np.ndarray  # (m,) int64 slot of each row
    obs: np.ndarray  # (m, D) float32 observation after the step
    terms: np.ndarray  # (m, T) reward terms in RewardTerms.names order
    reward: np.ndarray  # (m,) weighted sum of the terms
    terminated: np.ndarray  # (m,) bool
    truncated: np.ndarray  # (m,) bool
    outcome: np.ndarray  # (m,) int8 swarmpqa.codes.OUTCOME_CODES, NO_OUTCOME (0) while the period goes on
    partner: np.ndarray  # (m,) int8 kind (ROBOT, OBSTACLE, WALL) of the first contact partner, 0 for none
    period_end: np.ndarray  # (m,) bool: the robot's period ended (metrics taken; a lifelong arrival too)
    period_steps: np.ndarray  # (m,) steps of the period that ended (0 elsewhere)
    period_path: np.ndarray  # (m,) path length flown in it
    period_separation: np.ndarray  # (m,) its smallest rim gap to another robot (inf: none seen)
    pairs: np.ndarray  # (k, 3) int64 the step's contacts: (slot, partner kind, partner id), sorted, unique
    n: int  # robots per world (slot s is robot s % n of world s // n)
    metrics: dict[int, dict] = field(default_factory=dict)  # row -> PeriodTracker.finish dict (if asked)
    ends: int = -1  # rows with an outcome (0: no period ended, no crash), -1 when not counted

    @property
    def contacts(self) -> dict[int, Contacts]:
        """World -> its contacts (worlds with any), built from :attr:`pairs`."""
        return {w: Contacts.from_pairs(self.pairs, self.n, w) for w in np.unique(self.pairs[:, 0] // self.n).tolist()}


class WorldBatch:
    """``num_worlds`` independent worlds of ``config.scenario.n_agents`` robots each.

    Components (scenario generator, reward terms, sensor model) are shared by the worlds; every world
    has its own ``numpy`` generator (:attr:`rngs`), pymunk world, free-space grid and static geometry.
    ``world_configs`` (optional, one per world) lets worlds draw their maps differently: world ``w``'s
    resets follow ``world_configs[w]`` and ``scenarios[w]`` (configs that differ from ``config`` in
    :data:`swarmpqa.world_configs.MAP_FIELDS` only, checked by the caller); every step follows ``config``.
    """

    def __init__(self, config: SwarmConfig, num_worlds: int, scenario: Scenario, reward_terms: RewardTerms,
                 sensor_model: SonarModel, world_configs: Sequence[SwarmConfig] | None = None,
                 scenarios: Sequence[Scenario] | None = None) -> None:
        self.config, self.num_worlds = config, num_worlds
        self.scenario, self.reward_terms, self.sensor_model = scenario, reward_terms, sensor_model
        self.world_configs = list(world_configs) if world_configs is not None else [config] * num_worlds
        self.scenarios = list(scenarios) if scenarios is not None else [scenario] * num_worlds
        n = self.n = config.scenario.n_agents
        slots = num_worlds * n
        self.layout = ObsLayout.from_config(config)
        self._obs_size = self.layout.size
        self._turns = np.asarray(config.robot.turn_angles)
        self._two_radius = 2 * config.robot.radius
        self.rngs = [np.random.default_rng() for _ in range(num_worlds)]
        self.worlds: list[PhysicsWorld | None] = [None] * num_worlds
        self.free: list[FreeSpace | None] = [None] * num_worlds
        self._free_spaces = FreeSpaces(2 * num_worlds + 2)  # worlds on one map share its free space
        self.geometry: list[StaticGeometry | None] = [None] * num_worlds
        self.bank = GeometryBank(num_worlds, config)
        # the C addresses of every world's pymunk objects (set on reset), for the compiled solver step
        self._bodies = _solver.Bodies(space=np.zeros(num_worlds, np.int64), body=np.zeros(slots, np.int64),
                                      ident=np.zeros(slots, np.uint64),
                                      static_ident=np.zeros((num_worlds, 0), np.uint64),
                                      static_kind=np.zeros((num_worlds, 0), np.int64),
                                      static_index=np.zeros((num_worlds, 0), np.int64))
        self._bodies_plain = tuple(self._bodies)  # as the kernel takes it (swarmpqa._records)
        self._failed, self._deep = np.zeros(num_worlds, bool), np.zeros(slots, bool)  # the solver's roll-back flags
        self.positions = np.zeros((slots, 2))
        self.headings = np.zeros(slots)
        self.in_space = np.zeros(slots, bool)  # the robot is in its period (in its world)
        self.goals = np.zeros((slots, 2))
        self.velocities = np.zeros((slots, 2))
        self.tracker = t = PeriodTracker(slots, goal_radius=config.robot.goal_radius)
        self.num_steps = np.zeros(num_worlds, np.int64)
        self.clear = np.zeros(num_worlds, bool)  # the world's next step provably touches nothing
        # the kernels' records: the state arrays (never rebound, updated in place) and the constants
        # (as plain tuples: swarmpqa._records)
        self._robots = plain(_kernels.Robots(positions=self.positions, headings=self.headings,
                                             velocities=self.velocities, goals=self.goals, in_space=self.in_space))
        self._poses = plain(_solver.Poses(positions=self.positions, headings=self.headings, in_space=self.in_space))
        self._tallies = plain(_step_kernels.Tallies(steps=t.steps, path_length=t.path_length,
                                                    min_separation=t.min_separation, num_steps=self.num_steps))
        obs_params = self._pack_obs()
        rule_params = _step_kernels.RuleParams(
            n=n, lifelong=bool(config.scenario.lifelong), crash_ends=bool(config.crash_ends_period),
            max_steps=int(config.max_steps),
            codes=np.array([OUTCOME_GOAL, OUTCOME_COLLISION, OUTCOME_TIMEOUT], np.int8))
        self._obs_params, self._rule_params = plain(obs_params), plain(rule_params)
        self._solver_params = plain(_solver.params(n, config.robot.step_length, config.robot.n_substeps,
                                                   SETTLE_TOLERANCE, MAX_SETTLE))
        # the package's own sensor and rewards: the step's bookkeeping in one kernel call (same numbers)
        self._fused = type(sensor_model) is SonarModel and type(reward_terms) is RewardTerms
        if self._fused:
            self._step_params = plain(_fused_step.StepParams(
                n=n, goal_radius=float(config.robot.goal_radius), two_radius=float(self._two_radius),
                step_length=float(config.robot.step_length), weights=reward_terms.weights, obs_params=obs_params,
                reward_params=reward_terms.params(), rule_params=rule_params))

    @property
    def n_actions(self) -> int:
        return len(self._turns)

    def _pack_obs(self) -> _kernels.ObsParams:
        """The constants of :func:`swarmpqa._kernels.assemble_obs` (column offsets from :attr:`layout`)."""
        cfg, sl = self.config, self.layout.slices
        lo, hi = self.layout.bounds()
        offsets = (sl[k].start for k in ("hit_kind", "heading", "speed", "goal", "neighbors", "neighbor_mask"))
        off = dict(zip(("off_hit", "off_head", "off_speed", "off_goal", "off_nb", "off_mask"), map(int, offsets)))
        return _kernels.ObsParams(max_range=float(cfg.sensors.max_range), step_length=float(cfg.robot.step_length),
                                  nb_range=float(cfg.sensors.neighbor_range),
                                  diagonal=float(np.hypot(cfg.world.width, cfg.world.height)), **off, lo=lo, hi=hi)

    def world_slots(self, worlds: np.ndarray) -> np.ndarray:
        """All slots of ``worlds`` (ascending world indices), ascending."""
        return (np.asarray(worlds, np.int64)[:, None] * self.n + np.arange(self.n)).reshape(-1)

    # ------------------------------------------------------------------ reset
    def reset_world(self, w: int, opts: ResetOptions | None = None, rng: np.random.Generator | None = None) -> None:
        """A new period for every robot of world ``w``: a new map (or the old one with ``opts.keep_map``)
        and placement drawn from the world's generator, or from ``rng`` (a freshly seeded one), which
        then becomes the world's. Given starts, goals and headings replace the drawn ones; what needs
        the map is checked on it (:func:`swarmpqa.reset_options.check_on_map`), and a rejected reset
        leaves the world and its generator as they were. Call :meth:`observe_reset` for the first
        observations."""
        cfg, opts = self.world_configs[w], opts if opts is not None else ResetOptions()
        keep = opts.keep_map and self.worlds[w] is not None
        if keep:
            check_on_map(opts, self.worlds[w].obstacles, cfg, new_map=False)
        rng = rng if rng is not None else self.rngs[w]
        saved = rng.bit_generator.state
        try:
            if keep:
                obstacles, free = self.worlds[w].obstacles, self.free[w]
                placement = self.scenarios[w].place(cfg, rng, free, opts.start_distance, opts.goals)
            else:
                obstacles, free, placement, geometry = self._new_map(w, rng, opts.start_distance, opts.goals)
                check_on_map(opts, obstacles, cfg, new_map=True)
        except BaseException:
            rng.bit_generator.state = saved
            raise
        self.rngs[w] = rng
        starts = placement.starts if opts.starts is None else opts.starts
        goals = placement.goals if opts.goals is None else opts.goals
        headings = placement.headings if opts.headings is None else opts.headings
        sl = slice(w * self.n, (w + 1) * self.n)
        world = PhysicsWorld(cfg, obstacles, starts, wrap(headings), self.worlds[w] if keep else None)
        self.positions[sl], self.headings[sl], self.in_space[sl] = world.positions, world.headings, True
        # the world writes its poses straight into the batch arrays
        world.positions, world.headings, world.in_space = self.positions[sl], self.headings[sl], self.in_space[sl]
        self.worlds[w], self.free[w] = world, free
        self._set_addresses(w, world.addresses)
        if not keep:
            self.geometry[w] = geometry
            self.bank.set(w, geometry)
        self.goals[sl] = goals
        self.velocities[sl] = 0.0
        slots = np.arange(sl.start, sl.stop)
        self.tracker.begin(slots, starts, self.goals[sl])
        self.num_steps[w] = 0

    def _set_addresses(self, w: int, own: _solver.Bodies) -> None:
        """World ``w``'s row of the batch's address tables (``own``: its world's one-world tables); the
        static columns grow to the largest map seen."""
        sl = slice(w * self.n, (w + 1) * self.n)
        b = self._bodies
        b.space[w], b.body[sl], b.ident[sl] = own.space[0], own.body, own.ident
        k = own.static_ident.shape[1]
        if k > b.static_ident.shape[1]:
            grow = [np.pad(a, ((0, 0), (0, k - a.shape[1]))) for a in b[3:]]
            b = self._bodies = b._replace(static_ident=grow[0], static_kind=grow[1], static_index=grow[2])
            self._bodies_plain = tuple(b)
        b.static_kind[w] = 0
        b.static_ident[w, :k], b.static_kind[w, :k], b.static_index[w, :k] = (
            own.static_ident[0], own.static_kind[0], own.static_index[0])

    def _new_map(self, w: int, rng: np.random.Generator, start_distance: float | None, goals: np.ndarray | None
                 ) -> tuple[list, FreeSpace, Placement, StaticGeometry]:
        cfg, scenario = self.world_configs[w], self.scenarios[w]
        last: Exception | None = None
        for _ in range(20):  # structured scenarios redraw clutter that blocked a start or goal
            obstacles = scenario.obstacles(cfg, rng)
            geometry = StaticGeometry(obstacles, cfg)  # packs the outlines once for the sonar and here
            free = self._free_spaces.get(cfg, obstacles, geometry)
            try:
                return obstacles, free, scenario.place(cfg, rng, free, start_distance, goals), geometry
            except ValueError as err:
                last = err
        raise ValueError(f"could not build a map with reachable starts and goals: {last}")

    def observe_reset(self, worlds: np.ndarray) -> np.ndarray:
        """First observations (rows: :meth:`world_slots` of ``worlds``) of freshly reset worlds."""
        slots = self.world_slots(worlds)
        readings = self._sense(slots)
        self._update_clear(slots, readings)
        return self._observe(slots, readings, np.zeros(len(slots)))

    # ------------------------------------------------------------------ step
    def step(self, slots: np.ndarray, actions: np.ndarray, metrics: bool = False) -> StepRows:
        """Turn every robot in ``slots`` (ascending, all live robots of the worlds that step) by
        ``actions`` (valid action indices), move it, and apply the rules. With ``metrics`` the rows whose
        period ended get :meth:`PeriodTracker.finish`'s dict (shortest path included: costly)."""
        cfg = self.config
        m = len(slots)
        before, turned = np.empty((m, 2)), np.empty(m)
        _step_kernels.turn(slots, actions, self._turns, self.headings, self.positions, before, turned)
        pairs, hits = self._physics(slots, turned)
        if self._fused:
            return self._after_physics(slots, before, pairs, hits, metrics)
        moved, dist_before, dist_after = np.empty(m), np.empty(m), np.empty(m)
        arrived = np.empty(m, bool)
        _kernels.motion(slots, before, self.positions, self.goals, cfg.robot.goal_radius, self.velocities, moved,
                        dist_before, dist_after, arrived, self.tracker.steps, self.tracker.path_length)
        hit_static, hit_robot, partner = hits.hit_static, hits.hit_robot, hits.partner
        readings = self._sense(slots)
        gaps = readings.nb_dist - self._two_radius
        self._update_clear(slots, readings)
        terms = self.reward_terms(StepOutcome(readings.ranges, readings.kinds, gaps, hit_static, hit_robot,
                                              arrived, dist_before, dist_after))
        obs = self._observe(slots, readings, moved)
        rows = StepRows(slots, obs, terms, self.reward_terms.scalar(terms), np.empty(m, bool), np.empty(m, bool),
                        np.empty(m, np.int8), partner, np.empty(m, bool), np.empty(m, np.int64), np.empty(m),
                        np.empty(m), pairs, self.n)
        # steps and path length were counted by the motion kernel
        ends = _step_kernels.rules(slots, arrived, hit_static, hit_robot, gaps, self._rule_params, self._tallies,
                                   plain(_step_kernels.PeriodRows(
                                       terminated=rows.terminated, truncated=rows.truncated, outcome=rows.outcome,
                                       period_end=rows.period_end, period_steps=rows.period_steps,
                                       period_path=rows.period_path, period_separation=rows.period_separation)))
        rows.ends = ends
        if ends:
            self._end_periods(rows, metrics)
        return rows

    def _after_physics(self, slots: np.ndarray, before: np.ndarray, pairs: np.ndarray, hits: _solver.SolverOut,
                       metrics: bool) -> StepRows:
        """The rest of :meth:`step` in one kernel call (:mod:`swarmpqa._fused_step`; the same numbers)."""
        hit_static, hit_robot, partner = hits.hit_static, hits.hit_robot, hits.partner
        m = len(slots)
        obs = np.empty((m, self._obs_size), np.float32)
        floats = np.empty((m, 7))  # terms (4), reward, period path, period separation
        flags = np.empty((m, 3), bool)  # terminated, truncated, period end
        outcome, period_steps = np.empty(m, np.int8), np.empty(m, np.int64)
        ends = _fused_step.after_physics(slots, before, hit_static, hit_robot, self._robots, self._tallies,
                                         self.clear, tuple(self.bank.geometry), tuple(self.sensor_model.params),
                                         self._step_params, (obs, floats, flags, outcome, period_steps))  # StepOut
        rows = StepRows(slots, obs, floats[:, :4], floats[:, 4], flags[:, 0], flags[:, 1], outcome, partner,
                        flags[:, 2], period_steps, floats[:, 5], floats[:, 6], pairs, self.n, ends=ends)
        if ends:
            self._end_periods(rows, metrics)
        return rows

    def _physics(self, slots: np.ndarray, turned: np.ndarray) -> tuple[np.ndarray, _solver.SolverOut]:
        """Move every stepping world's robots (:func:`swarmpqa.world._solver.physics`: the solver step, or
        the contact-free glide where :attr:`clear`), roll back the rare world whose settle steps failed.
        Returns the step's contact rows and the kernel's record (the hit columns per row)."""
        m = len(slots)
        hits = np.empty((2, m), bool)
        out = _solver.SolverOut(hits[0], hits[1], np.empty(m, np.int8), self._failed, self._deep)
        pairs, failed = _solver.physics(slots, turned, self.clear, self._bodies_plain, self._poses,
                                        _solver.CHIPMUNK, _solver.scratch(), self._solver_params, tuple(out))
        if failed:
            for w in np.flatnonzero(out.failed).tolist():
                self.worlds[w].roll_back(np.flatnonzero(out.deep[w * self.n:(w + 1) * self.n]))
        return pairs, out

    def _end_periods(self, rows: StepRows, metrics: bool) -> None:
        """Rows with an outcome: robots whose period ended leave their world (or, lifelong, get a new goal);
        with ``metrics`` their periods' metrics dicts are taken first."""
        for k in np.flatnonzero(rows.outcome).tolist():
            if not rows.period_end[k]:
                continue  # a crash that does not end the period
            s = int(rows.slots[k])
            w, i = divmod(s, self.n)
            if metrics:
                outcome = OUTCOMES[rows.outcome[k] - 1]
                rows.metrics[k] = self.tracker.finish(s, outcome, PARTNER_NAMES.get(int(rows.partner[k])),
                                                      self.free[w])
            if rows.terminated[k] or rows.truncated[k]:
                self.worlds[w].remove(i)
            else:  # lifelong arrival
                self._new_goal(w, i)

    def _new_goal(self, w: int, i: int) -> None:
        s = w * self.n + i
        free = self.free[w]
        cand = free.main_placeable_centers()
        d = free.distances_to_main_placeable(self.positions[s])
        pool = np.flatnonzero(d >= self.config.scenario.min_start_goal_distance)
        if not len(pool):
            pool = np.arange(len(cand))
        self.goals[s] = cand[pool[int(self.rngs[w].integers(len(pool)))]]
        self.tracker.begin(np.array([s]), self.positions[s][None], self.goals[s][None])

    # ------------------------------------------------------------------ sensing and observations
    def _sense(self, slots: np.ndarray) -> Readings:
        return self.sensor_model.sense_batch(self.bank.geometry, self.positions, self.headings, self.in_space,
                                             slots, self.n)

    def _update_clear(self, slots: np.ndarray, readings: Readings) -> None:
        """Whether each world's next step provably touches nothing (see :meth:`PhysicsWorld.glide`)."""
        if readings.clearance is None:  # a sensor model without clearance: always take the solver
            self.clear[np.unique(slots // self.n)] = False
            return
        _step_kernels.clear_worlds(slots, self.n, readings.clearance, readings.nb_dist, self._two_radius,
                                   float(self.config.robot.step_length), self.clear)

    def _observe(self, slots: np.ndarray, readings: Readings, moved: np.ndarray) -> np.ndarray:
        """The (m, D) float32 observations of ``slots`` (layout: :mod:`swarmpqa.layout`)."""
        obs = np.empty((len(slots), self.layout.size), np.float32)
        _kernels.assemble_obs(slots, self._robots, readings.ranges, readings.kinds, readings.nb_index,
                              np.asarray(moved, float), self._obs_params, obs)
        return obs


def components(config: SwarmConfig, scenario: Scenario | None, reward_terms: RewardTerms | None,
               sensor_model: SonarModel | None) -> tuple[Scenario, RewardTerms, SonarModel]:
    """The given components, or the defaults for ``config``."""
    return (scenario if scenario is not None else make_scenario(config.scenario.name),
            reward_terms if reward_terms is not None else RewardTerms(config),
            sensor_model if sensor_model is not None else SonarModel(config))

