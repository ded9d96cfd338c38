"""Frozen, validated configuration for the swarm world.

Every section is a frozen dataclass whose ``__post_init__`` checks its own fields and raises a
``ValueError`` naming the offending field (``"robot.radius must be > 0, got -1"``). Whole configs are
built with :meth:`SwarmConfig.from_dict` (nested dicts) or :func:`config_from_kwargs` (flat keyword
options such as ``n_agents=8, obstacle_density=0.2``); both reject unknown keys.

Units: lengths are world units (the paper's pixels), angles are degrees in the config and radians
in code, the control step lasts one time unit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

SCENARIOS = ("random", "circle_swap", "corridor", "doorway")
OBSTACLE_SHAPES = ("rect", "circle", "polygon")
REWARD_TERMS = ("static", "dynamic", "goal", "task")


def _check(cond: bool, name: str, msg: str, value: Any) -> None:
    if not cond:
        raise ValueError(f"{name} {msg}, got {value!r}")


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _positive(section: str, obj: Any, *names: str) -> None:
    for n in names:
        v = getattr(obj, n)
        _check(_finite(v) and v > 0, f"{section}.{n}", "must be a finite number > 0", v)


@dataclass(frozen=True)
class WorldConfig:
    """The 2-D arena and its static obstacles.

    ``obstacle_density`` is the fraction of the arena's area covered by obstacles, measured on the
    occupancy grid of cell size ``grid_cell``; the generator hits it within one percentage point.
    ``obstacle_size`` bounds the characteristic size (side or diameter) of one obstacle.
    """

    width: float = 600.0
    height: float = 400.0
    obstacle_density: float = 0.1
    obstacle_shapes: tuple[str, ...] = OBSTACLE_SHAPES
    obstacle_size: tuple[float, float] = (20.0, 60.0)
    grid_cell: float = 2.0

    def __post_init__(self) -> None:
        _positive("world", self, "width", "height", "grid_cell")
        d = self.obstacle_density
        _check(_finite(d) and 0.0 <= d <= 0.5, "world.obstacle_density", "must be in [0, 0.5]", d)
        object.__setattr__(self, "obstacle_shapes", tuple(self.obstacle_shapes))
        _check(len(self.obstacle_shapes) > 0 and all(s in OBSTACLE_SHAPES for s in self.obstacle_shapes),
               "world.obstacle_shapes", f"must be a non-empty subset of {OBSTACLE_SHAPES}",
               self.obstacle_shapes)
        size = tuple(self.obstacle_size) if isinstance(self.obstacle_size, (tuple, list)) else ()
        lo, hi = size if len(size) == 2 else (None, None)
        _check(_finite(lo) and _finite(hi) and 0 < lo <= hi, "world.obstacle_size",
               "must be (min, max) with 0 < min <= max", self.obstacle_size)
        object.__setattr__(self, "obstacle_size", (float(lo), float(hi)))
        _check(hi < min(self.width, self.height) / 2, "world.obstacle_size",
               "max must be below half the smaller arena side", self.obstacle_size)
        _check(self.grid_cell <= lo / 2, "world.grid_cell", "must be at most half the smallest obstacle",
               self.grid_cell)


@dataclass(frozen=True)
class RobotConfig:
    """A circular robot that turns by one of ``turn_angles`` then moves ``step_length`` forward.

    The default turn angles are the paper's six actions (0, -20, -40, +20, +40, -180 degrees; positive
    is counter-clockwise, i.e. a left turn). The forward move is integrated in ``n_substeps`` physics
    sub-steps so that no robot tunnels through an obstacle or another robot.
    """

    radius: float = 5.0
    step_length: float = 5.0
    turn_angles_deg: tuple[float, ...] = (0.0, -20.0, -40.0, 20.0, 40.0, -180.0)
    n_substeps: int = 2
    goal_radius: float = 10.0

    def __post_init__(self) -> None:
        _positive("robot", self, "radius", "step_length", "goal_radius")
        object.__setattr__(self, "turn_angles_deg", tuple(float(a) for a in self.turn_angles_deg))
        _check(len(self.turn_angles_deg) >= 1 and all(_finite(a) for a in self.turn_angles_deg),
               "robot.turn_angles_deg", "must be a non-empty tuple of finite angles", self.turn_angles_deg)
        _check(isinstance(self.n_substeps, int) and 1 <= self.n_substeps <= 64, "robot.n_substeps",
               "must be an int in [1, 64]", self.n_substeps)
        _check(self.step_length / self.n_substeps <= self.radius, "robot.n_substeps",
               "must make step_length / n_substeps <= radius (no tunnelling)", self.n_substeps)

    @property
    def turn_angles(self) -> tuple[float, ...]:
        """The turn angles in radians."""
        return tuple(math.radians(a) for a in self.turn_angles_deg)


@dataclass(frozen=True)
class SensorConfig:
    """Range sensors and neighbour sensing.

    ``n_rays`` sonar rays are spread evenly over the front ``fov_deg`` degrees (index 0 is the
    rightmost ray, the middle one points straight ahead). A reading is the free distance from the
    robot's rim to what the ray hits, capped at ``max_range``. ``d_min`` and ``d_max`` are the paper's
    collision and influence distances of eq. (1). The ``k_neighbors`` nearest robots within
    ``neighbor_range`` (centre to centre) are observed as relative position and velocity.
    """

    n_rays: int = 7
    fov_deg: float = 180.0
    max_range: float = 80.0
    d_min: float = 2.0
    d_max: float = 30.0
    k_neighbors: int = 4
    neighbor_range: float = 80.0

    def __post_init__(self) -> None:
        _check(isinstance(self.n_rays, int) and 1 <= self.n_rays <= 64, "sensors.n_rays",
               "must be an int in [1, 64]", self.n_rays)
        _check(_finite(self.fov_deg) and 0 <= self.fov_deg <= 360, "sensors.fov_deg", "must be in [0, 360]",
               self.fov_deg)
        _positive("sensors", self, "max_range", "d_min", "d_max", "neighbor_range")
        _check(self.d_min < self.d_max, "sensors.d_max", "must exceed sensors.d_min", self.d_max)
        _check(self.d_max <= self.max_range, "sensors.d_max", "must be <= sensors.max_range", self.d_max)
        _check(isinstance(self.k_neighbors, int) and 0 <= self.k_neighbors <= 32, "sensors.k_neighbors",
               "must be an int in [0, 32]", self.k_neighbors)

    @property
    def ray_angles(self) -> tuple[float, ...]:
        """Ray directions relative to the heading, radians, right (negative) to left (positive)."""
        if self.n_rays == 1:
            return (0.0,)
        half = math.radians(self.fov_deg) / 2
        step = 2 * half / (self.n_rays - 1)
        return tuple(-half + i * step for i in range(self.n_rays))


@dataclass(frozen=True)
class RewardConfig:
    """Named reward terms and the weights that mix them into the env's scalar reward.

    Terms (all reported per agent in ``infos[agent]["reward_terms"]``):

    * ``static``  -- the paper's eq. (1) over wall/obstacle readings: -1 at or below ``d_min`` or on
      contact, ``-k * sum(1/d_i)`` over readings in ``(d_min, d_max]`` (``k`` = ``d_min / n_rays`` so
      the value stays in [-1, 0]), else 0.
    * ``dynamic`` -- the same form over robot readings and neighbour gaps; -1 on robot contact.
    * ``goal``    -- progress towards the goal in step lengths, in [-1, 1]; ``arrival`` on arrival.
    * ``task``    -- ``arrival`` at the goal, ``collision`` on a contact that ends the period, else
      ``step_cost``.
    """

    weights: Mapping[str, float] = field(
        default_factory=lambda: {"static": 0.1, "dynamic": 0.1, "goal": 0.1, "task": 1.0})
    arrival: float = 1.0
    collision: float = -1.0
    step_cost: float = -0.001

    def __post_init__(self) -> None:
        w = dict(self.weights)
        for k, v in w.items():
            _check(k in REWARD_TERMS, "rewards.weights", f"keys must be in {REWARD_TERMS}", k)
            _check(_finite(v), f"rewards.weights[{k!r}]", "must be finite", v)
        object.__setattr__(self, "weights", tuple(sorted(w.items())))
        for n in ("arrival", "collision", "step_cost"):
            _check(_finite(getattr(self, n)), f"rewards.{n}", "must be finite", getattr(self, n))

    @property
    def weight_map(self) -> dict[str, float]:
        return dict(self.weights)


@dataclass(frozen=True)
class ScenarioConfig:
    """Where robots start and where their goals are.

    ``start_distance`` (optional) places each start about that far from its goal (the paper's
    curriculum moves it outward period by period); ``None`` draws starts anywhere free and reachable.
    ``clearance`` is the free margin kept around starts and goals. ``lifelong`` gives a robot a new goal
    on arrival instead of retiring it.
    """

    name: str = "random"
    n_agents: int = 8
    start_distance: float | None = None
    min_start_goal_distance: float = 50.0
    clearance: float = 4.0
    lifelong: bool = False

    def __post_init__(self) -> None:
        _check(self.name in SCENARIOS, "scenario.name", f"must be one of {SCENARIOS}", self.name)
        _check(isinstance(self.n_agents, int) and not isinstance(self.n_agents, bool) and self.n_agents >= 1,
               "scenario.n_agents", "must be an int >= 1", self.n_agents)
        if self.start_distance is not None:
            _positive("scenario", self, "start_distance")
        _check(_finite(self.min_start_goal_distance) and self.min_start_goal_distance >= 0,
               "scenario.min_start_goal_distance", "must be >= 0", self.min_start_goal_distance)
        _check(_finite(self.clearance) and self.clearance >= 0, "scenario.clearance", "must be >= 0",
               self.clearance)
        _check(isinstance(self.lifelong, bool), "scenario.lifelong", "must be a bool", self.lifelong)


@dataclass(frozen=True)
class SwarmConfig:
    """The whole environment configuration (see each section's docstring)."""

    world: WorldConfig = field(default_factory=WorldConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    max_steps: int = 5000
    crash_ends_period: bool = True

    def __post_init__(self) -> None:
        _check(isinstance(self.max_steps, int) and not isinstance(self.max_steps, bool) and self.max_steps >= 1,
               "max_steps", "must be an int >= 1", self.max_steps)
        _check(isinstance(self.crash_ends_period, bool), "crash_ends_period", "must be a bool",
               self.crash_ends_period)
        w, r, s = self.world, self.robot, self.scenario
        footprint = math.pi * (2 * r.radius + s.clearance) ** 2
        free = w.width * w.height * (1 - w.obstacle_density)
        # starts and goals both need a disc of free space each; ask for at most a third of it
        _check(2 * s.n_agents * footprint <= free / 3, "scenario.n_agents",
               f"is more than the free space allows (at most {int(free / 3 / (2 * footprint))} robots "
               f"of radius {r.radius} at density {w.obstacle_density})", s.n_agents)
        _check(s.min_start_goal_distance < math.hypot(w.width, w.height) / 2,
               "scenario.min_start_goal_distance", "must be below half the arena diagonal",
               s.min_start_goal_distance)
        _check(r.radius * 4 < min(w.width, w.height), "robot.radius", "is too large for the arena",
               r.radius)

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SwarmConfig:
        """Build from nested dicts (``{"world": {...}, "max_steps": 100}``); unknown keys raise."""
        if not isinstance(data, Mapping):
            raise ValueError(f"config must be a mapping, got {type(data).__name__}")
        sections = {f.name: f for f in fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key not in sections:
                raise ValueError(f"unknown config key {key!r}; known: {sorted(sections)}")
            sub = _SECTION_TYPES.get(key)
            if sub is not None and isinstance(value, Mapping):
                kwargs[key] = _build(sub, value, key)
            else:
                kwargs[key] = value
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready nested dict that :meth:`from_dict` turns back into an equal config."""
        d = dataclasses.asdict(self)
        d["rewards"]["weights"] = dict(self.rewards.weights)
        return _jsonable(d)

    def replace(self, **flat: Any) -> SwarmConfig:
        """A copy with flat options changed (the keys of :func:`config_from_kwargs`)."""
        return config_from_kwargs(self, **flat)


_SECTION_TYPES: dict[str, type] = {
    "world": WorldConfig, "robot": RobotConfig, "sensors": SensorConfig,
    "rewards": RewardConfig, "scenario": ScenarioConfig,
}


def _build(cls: type, data: Mapping[str, Any], section: str) -> Any:
    names = {f.name for f in fields(cls)}
    for k in data:
        if k not in names:
            raise ValueError(f"unknown config key {section}.{k!r}; known: {sorted(names)}")
    return cls(**data)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


# flat option name -> (section, field); "scenario" (a string) is the scenario's name
_ALIASES = {"scenario": ("scenario", "name"), "reward_weights": ("rewards", "weights")}


def _flat_index() -> dict[str, tuple[str | None, str]]:
    index: dict[str, tuple[str | None, str]] = {}
    for sec, cls in _SECTION_TYPES.items():
        for f in fields(cls):
            index.setdefault(f.name, (sec, f.name))
    for f in fields(SwarmConfig):
        if f.name not in _SECTION_TYPES:
            index[f.name] = (None, f.name)
    index.update(_ALIASES)
    return index


FLAT_OPTIONS: dict[str, tuple[str | None, str]] = _flat_index()


def config_from_kwargs(base: SwarmConfig | None = None, **kwargs: Any) -> SwarmConfig:
    """Map flat keyword options (``n_agents=8, obstacle_density=0.1, scenario="doorway"``) onto a config.

    Section dicts (``world={...}``) and whole section objects are accepted too. Unknown keys raise a
    ``ValueError`` that lists the known ones.
    """
    base = base or SwarmConfig()
    sections: dict[str, dict[str, Any]] = {}
    top: dict[str, Any] = {}
    for key, value in kwargs.items():
        if key in _SECTION_TYPES and not (key == "scenario" and isinstance(value, str)):
            if isinstance(value, _SECTION_TYPES[key]):
                top[key] = value
                continue
            if not isinstance(value, Mapping):
                raise ValueError(f"{key} must be a mapping or {_SECTION_TYPES[key].__name__}, got {value!r}")
            names = {f.name for f in fields(_SECTION_TYPES[key])}
            for k in value:
                if k not in names:
                    raise ValueError(f"unknown config key {key}.{k!r}; known: {sorted(names)}")
            sections.setdefault(key, {}).update(value)
            continue
        if key not in FLAT_OPTIONS:
            raise ValueError(f"unknown option {key!r}; known: {sorted(FLAT_OPTIONS)}")
        sec, name = FLAT_OPTIONS[key]
        if sec is None:
            top[name] = value
        else:
            sections.setdefault(sec, {})[name] = value
    new_sections = {
        sec: dataclasses.replace(top.pop(sec, getattr(base, sec)), **changes)
        for sec, changes in sections.items()
    }
    return dataclasses.replace(base, **top, **new_sections)
