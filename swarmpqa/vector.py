"""Many independent swarm worlds stepped together, with array inputs and outputs.

## Description
:class:`SwarmVectorEnv` holds ``num_envs`` worlds of ``n_agents`` robots each and steps them all in one
call: the sensing, reward and bookkeeping kernels run once over every robot of every world, and only the
pymunk solver runs world by world (worlds in which nothing can touch skip it, all at once). The rules
are those of :class:`swarmpqa.env.SwarmEnv` -- the same code (:class:`swarmpqa.worlds.WorldBatch`) -- so
world ``w`` follows exactly the trajectory of a single env reset with seed ``seed + w`` and given the
same actions. Built by :func:`swarmpqa.vector_env`.

## Action space
``actions``: an integer array ``(num_envs, n_agents)`` of indices into the turn table (``Discrete(6)``
per robot, :attr:`single_action_space`). Entries of robots that are not alive are ignored.

## Observation space
``obs``: ``float32`` ``(num_envs, n_agents, D)`` in the layout of :class:`swarmpqa.layout.ObsLayout`
(:attr:`single_observation_space` per robot). A robot that acted in the step reads its observation
after it (its last one, if its period ended then); rows of robots that did not act are zeros.

## Rewards
``rewards``: ``(num_envs, n_agents)`` float, the weighted sum of the named terms
(``infos["reward_terms"]``, ``(num_envs, n_agents, T)`` in ``reward_names`` order); 0 where not alive.

## Episode end and autoreset
A robot's period ends as in the single env (goal, crash when ``crash_ends_period``, ``max_steps``):
``terminations`` / ``truncations`` ``(num_envs, n_agents)`` are True on that step only, and the robot
then leaves its world (``alive`` False) until the world resets. A world's episode ends when none of its
robots is left. With ``autoreset=True`` (default) the world is reset **in the same step**, as
Gymnasium's ``AutoresetMode.SAME_STEP``: ``obs[w]`` is already the first observation of the new
episode, ``infos["final_obs"][w]`` holds the observations after the last step (rows of the robots that
acted in it), ``infos["_final_obs"][w]`` is True, and the reset draws from world ``w``'s own generator,
as ``SwarmEnv.reset()`` without a seed would. With ``autoreset=False`` finished worlds stay empty until
:meth:`reset_worlds`; stepping a world without live robots changes nothing in it.

## Task source
``tasks`` (optional) says what a world's next episode is: ``tasks(w)`` returns ``(seed, options)``, a
reset seed and ``SwarmEnv.reset`` options for world ``w``. It is consulted by every reset that is given
neither a seed nor options -- ``reset()``, ``reset_worlds(worlds)`` and every autoreset -- once per reset
world in ascending world order, so a caller can feed all worlds one stream of tasks, e.g. new starts and
goals on a kept map (``(seed, {"keep_map": True})``: the world then follows ``SwarmEnv.reset(seed=seed,
options={"keep_map": True})`` exactly). Resets given a seed or options do not consult it. An autoreset
draws and checks every finishing world's task before it resets any. When the source fails (raises
anything, or returns a bad task) or a world's reset is rejected on its new map (a start on an obstacle),
the step still returns its outputs (``infos["reset_error"]`` says why; the worlds concerned are left as
they were, the others reset), and the next ``step`` raises ``ValueError`` before anything moves, until
``reset_worlds`` resets those worlds: no world silently stops living.

## Infos
A dict of arrays, every entry shaped ``(num_envs, n_agents, ...)`` unless noted:
``alive`` (robots that acted in this step: where the other outputs are meaningful), ``reward_terms``,
``outcome`` (``int8``: 0 none, else ``1 + OUTCOMES.index(name)``: goal, collision, timeout; a crash that
does not end the period reports ``collision`` too), ``partner`` (``int8`` kind of the first contact
partner: 0 none, 1 robot, 2 obstacle, 3 wall), ``period_end``, ``period_steps``, ``period_path_length``
and ``period_min_separation`` (of the period that ended this step; NaN where none, or where no other
robot came within sensing range), ``episode_steps`` ``(num_envs,)`` (steps of each world's episode,
counted before any reset), ``contacts`` ``(num_envs, n_agents, 3)`` (this step's contact pairs of each
robot that acted, by partner kind: robot, obstacle, wall; a robot touching two obstacles counts two, as the
single env's ``events``), ``final_obs`` and ``_final_obs`` (above). With ``metrics=True``,
``period_metrics`` maps ``(world, robot)`` to the metrics dict of each period that ended in the step,
exactly the single env's ``infos[agent]["metrics"]`` (its shortest path is an A* on the world's grid:
costly, hence off by default).

## Seeding
``reset(seed=s)`` seeds world ``w`` with ``s + w`` (Gymnasium's vector convention); ``seed`` may also
be a sequence of ``num_envs`` seeds. Unseeded resets continue every world's generator.

## Worlds of several maps
``world_configs`` (one :class:`~swarmpqa.config.SwarmConfig` per world) lets the worlds draw their maps
differently -- obstacle density, shapes and sizes, scenario (:data:`swarmpqa.world_configs.MAP_FIELDS`,
read at resets only) -- while every step follows ``config``; a world config that differs from ``config``
in anything else is refused (``ValueError`` naming the world and the field). World ``w`` then follows
the single env of ``world_configs[w]`` exactly. ``swarmpqa.vector_env(..., world_options=[...])`` takes
the per-world flat options.

## Arguments
``SwarmVectorEnv(num_envs, config=None, scenario=None, reward_terms=None, sensor_model=None,
autoreset=True, tasks=None, metrics=False, world_configs=None)``; ``swarmpqa.vector_env(num_envs,
n_agents, autoreset=True, tasks=None, metrics=False, world_options=None, **flat_options)``.
``reset`` options are those of ``SwarmEnv.reset`` for every world, with ``starts``/``goals``/``headings``
shaped ``(num_envs, n_agents, ...)``, checked as :mod:`swarmpqa.reset_options` says before any world
changes; what needs a world's new map is checked on it, and a world rejected there is left as it was
(the error names it; worlds reset before it in the same call keep their new episodes).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from swarmpqa import validation as check
from swarmpqa.config import SwarmConfig, config_from_kwargs
from swarmpqa.layout import ObsLayout
from swarmpqa.reset_options import ResetOptions, parse_reset_options
from swarmpqa.rewards import RewardTerms
from swarmpqa.scenarios import Scenario, make_scenario
from swarmpqa.sensors import SonarModel
from swarmpqa.vector_infos import PER_ROBOT, fresh_infos, live_actions, scatter_rows
from swarmpqa.world_configs import check_world_configs, world_configs_from_options
from swarmpqa.worlds import WorldBatch, components

TaskSource = Callable[[int], tuple[int, Mapping[str, Any]]]  # world -> (reset seed, reset options)
# sizes checked before anything is allocated: worlds, robots over all worlds, observation floats of a step
MAX_WORLDS = 2**16
MAX_SLOTS = 2**20
MAX_OBS_FLOATS = 2**27  # 512 MiB of float32 observations


class SwarmVectorEnv:
    """``num_envs`` swarm worlds as one array env (see the module docstring)."""

    metadata = {"name": "swarmpqa_vector_v0", "autoreset_mode": "same-step"}

    def __init__(self, num_envs: int, config: SwarmConfig | None = None, scenario: Scenario | None = None,
                 reward_terms: RewardTerms | None = None, sensor_model: SonarModel | None = None,
                 autoreset: bool = True, tasks: TaskSource | None = None, metrics: bool = False,
                 world_configs: Sequence[SwarmConfig] | None = None) -> None:
        if tasks is not None and not callable(tasks):
            raise ValueError(f"tasks must be a callable world -> (seed, options) or None, got {type(tasks).__name__}")
        self.tasks = tasks
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= num_envs <= MAX_WORLDS:
            raise ValueError(f"num_envs must be an int in [1, {MAX_WORLDS:,}], got {num_envs!r}")
        self.config = config if config is not None else SwarmConfig()
        if not isinstance(self.config, SwarmConfig):
            raise ValueError(f"config must be a SwarmConfig, got {type(self.config).__name__}")
        self.num_envs, self.n_agents = int(num_envs), self.config.scenario.n_agents
        slots = self.num_envs * self.n_agents
        if slots > MAX_SLOTS:
            raise ValueError(f"num_envs x n_agents must be <= {MAX_SLOTS:,} robots, got {self.num_envs:,} x "
                             f"{self.n_agents:,} = {slots:,}")
        width = ObsLayout.from_config(self.config).size
        if slots * width > MAX_OBS_FLOATS:
            raise ValueError(f"num_envs x n_agents x observation width must be <= {MAX_OBS_FLOATS:,} floats "
                             f"(512 MiB a step), got {slots:,} x {width} = {slots * width:,}")
        self.autoreset = bool(autoreset)
        if not isinstance(metrics, (bool, np.bool_)):
            raise ValueError(f"metrics must be a bool, got {metrics!r}")
        self.metrics = bool(metrics)
        self.render_mode = None  # no rendering of a batch (render a SwarmEnv of the same seed instead)
        self.scenario, self.reward_terms, self.sensor_model = components(self.config, scenario, reward_terms,
                                                                         sensor_model)
        scenarios = None
        if world_configs is not None:
            if scenario is not None:
                raise ValueError("pass scenario or world_configs, not both (each world's scenario is its config's)")
            world_configs = check_world_configs(self.config, world_configs, self.num_envs)
            made = {c.scenario.name: make_scenario(c.scenario.name) for c in world_configs}
            scenarios = [made[c.scenario.name] for c in world_configs]
        self.batch = WorldBatch(self.config, self.num_envs, self.scenario, self.reward_terms, self.sensor_model,
                                world_configs, scenarios)
        self.obs_layout = self.batch.layout
        self._obs_size = self.obs_layout.size
        self.reward_names = tuple(self.reward_terms.names)
        lo, hi = self.obs_layout.bounds()
        self.single_observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self.single_action_space = spaces.Discrete(self.batch.n_actions)
        shape = (self.num_envs, self.n_agents)
        self.observation_space = spaces.Box(np.broadcast_to(lo, shape + lo.shape),
                                            np.broadcast_to(hi, shape + hi.shape), dtype=np.float32)
        self.action_space = spaces.MultiDiscrete(np.full(shape, self.batch.n_actions))
        self._started = False
        self._stranded: dict[int, str] = {}  # worlds an autoreset could not reset (their task source failed)

    # ------------------------------------------------------------------ state
    @property
    def stranded(self) -> dict[int, str]:
        """Worlds whose autoreset failed, with the reason; :meth:`step` refuses to run until they are reset."""
        return dict(self._stranded)

    @property
    def alive(self) -> np.ndarray:
        """(num_envs, n_agents) bool: robots that will act in the next step."""
        return self.batch.in_space.reshape(self.num_envs, self.n_agents).copy()

    @property
    def positions(self) -> np.ndarray:
        """(num_envs, n_agents, 2) robot positions (a view)."""
        return self.batch.positions.reshape(self.num_envs, self.n_agents, 2)

    @property
    def goals(self) -> np.ndarray:
        return self.batch.goals.reshape(self.num_envs, self.n_agents, 2)

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | Sequence[int] | None = None, options: Mapping[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reset every world; returns ``obs`` (num_envs, n_agents, D) and the infos of a fresh step."""
        return self.reset_worlds(np.arange(self.num_envs), seed, options)

    def reset_worlds(self, worlds: np.ndarray | Sequence[int], seed: int | Sequence[int] | None = None,
                     options: Mapping[str, Any] | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reset only ``worlds`` (indices, or a bool mask of ``num_envs``); the others are untouched.

        ``seed`` (an int: world ``w`` gets ``seed + w``; or one seed per reset world) reseeds them.
        Returns the whole batch's observations (the others' current ones) and fresh-step infos.
        """
        worlds = self._world_index(worlds)
        if not len(worlds):  # nothing to reset: the batch as it stands
            if not self._started:
                raise RuntimeError("call reset() before resetting no world")
            return self._obs.copy(), self._fresh_infos()
        if seed is None and options is None and self.tasks is not None:
            seeds, per_world = self._draw_tasks(worlds)
        else:
            per_world = self._world_options(options, worlds)  # raises before anything changes
            seeds = self._seeds(seed, worlds)
        failed = None
        for k, w in enumerate(worlds.tolist()):
            rng = None if seeds is None else np.random.default_rng(seeds[k])
            try:
                self.batch.reset_world(w, per_world[k], rng)
            except ValueError as err:  # a start or goal on world w's new map: that world is left as it was
                failed = ValueError(f"world {w}: {err} (worlds before it in this call were reset)")
                failed.__cause__, worlds = err, worlds[:k]
                break
        if not self._started:
            if failed is not None:  # the batch has never been reset: nothing half-made may be stepped
                raise failed
            self._obs = np.zeros((self.num_envs, self.n_agents, self.obs_layout.size), np.float32)
            self._started = True
        if len(worlds):  # those reset (all of them, or those before a rejected one) are observed and live
            first = self.batch.observe_reset(worlds)
            for w in worlds.tolist():
                self._stranded.pop(int(w), None)
            self._obs[worlds] = first.reshape(len(worlds), self.n_agents, -1)
        if failed is not None:
            raise failed
        return self._obs.copy(), self._fresh_infos()

    def _world_index(self, worlds: Any) -> np.ndarray:
        arr = np.asarray(worlds)
        if arr.dtype == bool:
            if arr.shape != (self.num_envs,):
                raise ValueError(f"worlds mask must have shape ({self.num_envs},), got {arr.shape}")
            return np.flatnonzero(arr)
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer) and arr.size:
            raise ValueError(f"worlds must be a 1-D array of world indices or a bool mask, got {worlds!r}")
        arr = np.unique(arr.astype(np.int64))
        if arr.size and (arr[0] < 0 or arr[-1] >= self.num_envs):
            raise ValueError(f"worlds must lie in [0, {self.num_envs}), got {worlds!r}")
        return arr

    def _seeds(self, seed: Any, worlds: np.ndarray) -> list[int] | None:
        if seed is None:
            return None
        if check.is_integer(seed) and seed >= 0:
            return [int(seed) + int(w) for w in worlds]
        seeds = list(seed) if isinstance(seed, (list, tuple, np.ndarray)) else None
        if seeds is None or len(seeds) != len(worlds) or not all(check.is_integer(s) and s >= 0 for s in seeds):
            raise ValueError(f"seed must be None, an int >= 0 or {len(worlds)} such ints (one per reset world), "
                             f"got {seed!r}")
        return [int(s) for s in seeds]

    def _draw_tasks(self, worlds: np.ndarray) -> tuple[list[int], list[ResetOptions]]:
        """Seed and checked options of each world's next task, from :attr:`tasks` (checked before any reset)."""
        seeds, opts = [], []
        for w in worlds.tolist():
            drawn = self.tasks(w)
            if not (isinstance(drawn, tuple) and len(drawn) == 2 and check.is_integer(drawn[0]) and drawn[0] >= 0):
                raise ValueError(f"tasks({w}) must return (seed, options) with an int seed >= 0, got {drawn!r}")
            try:
                opts.append(parse_reset_options(drawn[1], self.config))
            except ValueError as err:
                raise ValueError(f"tasks({w}): {err}") from err
            seeds.append(int(drawn[0]))
        return seeds, opts

    def _world_options(self, options: Mapping[str, Any] | None, worlds: np.ndarray) -> list[ResetOptions]:
        """Each reset world's checked options: ``starts``/``goals``/``headings`` have a leading world axis."""
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"reset options must be a mapping (dict) or None, got {type(options).__name__}")
        options = dict(options or {})
        out = []
        for w in worlds.tolist():
            mine = dict(options)
            for key in ("starts", "goals", "headings"):
                value = options.get(key)
                if value is not None:
                    arr = np.asarray(value)
                    if arr.ndim == 0 or len(arr) != self.num_envs:
                        raise ValueError(f"reset option {key!r} must have a leading axis of num_envs = "
                                         f"{self.num_envs} (one row per world), got shape {arr.shape}")
                    mine[key] = arr[w]
            try:
                out.append(parse_reset_options(mine, self.config))
            except ValueError as err:
                raise ValueError(f"world {w}: {err}") from err
        return out

    @property
    def world_configs(self) -> list[SwarmConfig]:
        """Each world's config (what its resets draw its map from; ``config`` for every world by default)."""
        return self.batch.world_configs

    # ------------------------------------------------------------------ step
    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """One step of every world (see the module docstring for the outputs and the autoreset)."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self._stranded:  # an autoreset's task source failed: nothing moves until those worlds are reset
            worlds, err = sorted(self._stranded), "; ".join(dict.fromkeys(self._stranded.values()))
            raise ValueError(f"worlds {worlds} finished but their autoreset failed ({err}); "
                             "reset them with reset_worlds (a seed, options, or a working task source)")
        alive = self.batch.in_space.copy()
        slots, acts = self._validate(actions, alive)
        E, N, D = self.num_envs, self.n_agents, self._obs_size
        obs = np.zeros((E * N, D), np.float32)
        rewards = np.zeros(E * N)
        term, trunc = np.zeros(E * N, bool), np.zeros(E * N, bool)
        infos = self._fresh_infos()
        finished = np.zeros(E, bool)
        if len(slots):
            rows = self.batch.step(slots, acts, metrics=self.metrics)
            scatter_rows(slots, (rows.obs, rows.reward, rows.terminated, rows.truncated, rows.terms, rows.outcome,
                                 rows.partner, rows.period_end, rows.period_steps, rows.period_path,
                                 rows.period_separation),
                         rows.pairs, alive, self.batch.in_space,
                         (obs, rewards, term, trunc, *(infos[k] for k in PER_ROBOT), finished))
            if self.metrics and rows.metrics:
                infos["period_metrics"] = {divmod(int(rows.slots[k]), N): m for k, m in rows.metrics.items()}
            infos["episode_steps"] = self.batch.num_steps.copy()
        obs = obs.reshape(E, N, D)
        if self.autoreset and finished.any():
            infos["final_obs"][finished] = obs[finished]
            infos["_final_obs"][:] = finished
            worlds = self._autoreset(np.flatnonzero(finished))
            if self._stranded:
                infos["reset_error"] = "; ".join(dict.fromkeys(self._stranded.values()))
            if len(worlds):
                obs[worlds] = self.batch.observe_reset(worlds).reshape(len(worlds), N, D)
        self._obs = obs
        return obs.copy(), rewards.reshape(E, N), term.reshape(E, N), trunc.reshape(E, N), infos

    def _autoreset(self, worlds: np.ndarray) -> np.ndarray:
        """Reset the finished ``worlds`` (their tasks all drawn and checked first); returns those reset.

        A world whose task cannot be drawn, or whose reset is rejected on its new map, is left as it was and
        recorded in :attr:`_stranded` (every finishing world, when the task source itself fails), so the
        step's outputs still come back and the next step refuses to run until those worlds are reset."""
        if self.tasks is None:
            tasks: list[tuple[Any, Any]] = [(None, None)] * len(worlds)
        else:
            try:
                seeds, opts = self._draw_tasks(worlds)
            except Exception as err:  # noqa: BLE001 - any failure of the caller's source strands, never kills
                self._stranded = {int(w): _reason(err) for w in worlds}
                return worlds[:0]
            tasks = [(np.random.default_rng(s), o) for s, o in zip(seeds, opts)]
        done = []
        for w, (rng, opt) in zip(worlds.tolist(), tasks):
            try:
                self.batch.reset_world(w, opt, rng)
            except Exception as err:  # noqa: BLE001 - world w is left as it was (reset_world's contract)
                self._stranded[int(w)] = f"world {w}: {_reason(err)}"
            else:
                done.append(w)
        return np.asarray(done, dtype=np.int64)

    def _validate(self, actions: Any, alive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The live slots and their actions, in slot order; ``ValueError`` naming the first bad entry."""
        shape = (self.num_envs, self.n_agents)
        arr = np.asarray(actions)
        if arr.shape != shape:
            raise ValueError(f"actions must be an array of shape {shape}, got {arr.shape}")
        if arr.dtype.kind not in "iu":  # integers (bool is kind "b")
            raise ValueError(f"actions must be integers, got dtype {arr.dtype}")
        flat = arr.reshape(-1)
        if flat.dtype != np.int64:
            flat = flat.astype(np.int64)  # (an unsigned entry past int64's range turns negative: refused too)
        slots, live, bad = live_actions(flat, alive, self.batch.n_actions)
        if bad >= 0:
            w, i = divmod(int(bad), self.n_agents)
            raise ValueError(f"action for world {w} robot {i} must be in [0, {self.batch.n_actions}), "
                             f"got {int(arr[w, i])}")
        return slots, live

    def _fresh_infos(self) -> dict[str, np.ndarray]:
        return fresh_infos(self.num_envs, self.n_agents, len(self.reward_names), self._obs_size,
                           self.batch.num_steps, self.metrics)

    def close(self) -> None:
        """Nothing to release (kept for the vector-env protocol)."""


def _reason(err: BaseException) -> str:
    """An exception as a sentence: its message, with its type where that is not ``ValueError``."""
    return str(err) if type(err) is ValueError else f"{type(err).__name__}: {err}"


def vector_env(num_envs: int, n_agents: int = 8, autoreset: bool = True, tasks: TaskSource | None = None,
               metrics: bool = False, world_options: Sequence[Mapping[str, Any]] | None = None,
               **options: Any) -> SwarmVectorEnv:
    """A :class:`SwarmVectorEnv` of ``num_envs`` worlds from flat options (as :func:`swarmpqa.parallel_env`);
    ``world_options`` (one mapping per world) changes world ``w``'s map options (``obstacle_density``,
    ``scenario``, ...: :data:`swarmpqa.world_configs.MAP_FIELDS`) over ``options``."""
    config = config_from_kwargs(n_agents=n_agents, **options)
    worlds = None if world_options is None else world_configs_from_options(config, world_options)
    return SwarmVectorEnv(num_envs, config, autoreset=autoreset, tasks=tasks, metrics=metrics, world_configs=worlds)
