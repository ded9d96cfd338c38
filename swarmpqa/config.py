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

from swarmpqa import validation as check

SCENARIOS = ("random", "circle_swap", "corridor", "doorway")
OBSTACLE_SHAPES = ("rect", "circle", "polygon")
REWARD_TERMS = ("static", "dynamic", "goal", "task")
# sensor layouts (SensorConfig.layout): "front" spreads n_rays evenly over the front fov_deg; "paper" is the
# paper's seven sonars, five over the front half and two flanking straight back (degrees, right to left)
SENSOR_LAYOUTS = ("front", "paper")
PAPER_RAY_ANGLES_DEG = (-150.0, -90.0, -45.0, 0.0, 45.0, 90.0, 150.0)
# a ray is a *front* ray (one that eq. 1 and eq. 3 sum over) when it lies within this of the heading
FRONT_HALF_ANGLE = math.pi / 2


# memory-sized fields are bounded before anything is allocated (the occupancy grid has one cell per
# grid_cell x grid_cell; the free-space grid, distance fields and bucket grids scale with it)
MAX_GRID_CELLS = 2**24
MAX_AGENTS = 2**16
MAX_STEPS = 10**12


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _check(cond: bool, name: str, msg: str, value: Any) -> None:
    if not cond:
        raise ValueError(f"{name} {msg}, got {value!r}")


def _positive(section: str, obj: Any, *names: str) -> None:
    for n in names:
        _set(obj, n, check.number(getattr(obj, n), f"{section}.{n}", lo=0, lo_open=True))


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
        cells = self.width * self.height / self.grid_cell**2
        if cells > MAX_GRID_CELLS:
            raise ValueError(f"world.width x world.height / world.grid_cell**2 (occupancy grid cells) must be "
                             f"<= {MAX_GRID_CELLS:,} (e.g. 8192 x 8192 at grid_cell 2), got {cells:,.0f} "
                             f"(width {self.width:g}, height {self.height:g}, grid_cell {self.grid_cell:g})")
        _set(self, "obstacle_density", check.number(self.obstacle_density, "world.obstacle_density", lo=0, hi=0.5))
        shapes = check.sequence(self.obstacle_shapes, "world.obstacle_shapes",
                            lambda x, n: check.choice(x, n, OBSTACLE_SHAPES), min_len=1, max_len=len(OBSTACLE_SHAPES),
                            what="shape names")
        _check(len(set(shapes)) == len(shapes), "world.obstacle_shapes", "must not repeat a shape", shapes)
        _set(self, "obstacle_shapes", shapes)
        lo, hi = check.sequence(self.obstacle_size, "world.obstacle_size",
                            lambda x, n: check.number(x, n, lo=0, lo_open=True), min_len=2, max_len=2,
                            what="sizes (min, max)")
        _check(lo <= hi, "world.obstacle_size", "must be (min, max) with 0 < min <= max", self.obstacle_size)
        _set(self, "obstacle_size", (lo, hi))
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
        _set(self, "turn_angles_deg", check.sequence(self.turn_angles_deg, "robot.turn_angles_deg", check.number,
                                                 min_len=1, max_len=64, what="finite angles"))
        _set(self, "n_substeps", check.integer(self.n_substeps, "robot.n_substeps", lo=1, hi=64))
        _check(self.step_length / self.n_substeps <= self.radius, "robot.n_substeps",
               "must make step_length / n_substeps <= radius (no tunnelling)", self.n_substeps)

    @property
    def turn_angles(self) -> tuple[float, ...]:
        """The turn angles in radians."""
        return tuple(math.radians(a) for a in self.turn_angles_deg)


@dataclass(frozen=True)
class SensorConfig:
    """Range sensors and neighbour sensing.

    ``layout`` names where the ``n_rays`` sonar rays point (:data:`SENSOR_LAYOUTS`):

    * ``"front"`` (the default) spreads them evenly over the front ``fov_deg`` degrees, the middle one
      straight ahead;
    * ``"paper"`` is the paper's ring of seven sonars (``n_rays`` must be 7 and ``fov_deg`` 180): five
      over the front 180 degrees at -90, -45, 0, +45 and +90 degrees, whose readings are the five that
      the paper's eq. (1) and eq. (3) sum over, and two rear rays at -150 and +150 degrees. The paper's
      figure of the ring is lost; the text fixes only the five front readings. The rear pair flanks
      straight back because the action set includes a -180 degree turn: with them that manoeuvre is not
      made blind, while the front five stay exactly as printed.

    :attr:`ray_angles` run from the rightmost ray (index 0, most negative) to the leftmost;
    :attr:`front_rays` are the indices of the rays within 90 degrees of the heading, the readings the
    static reward (eq. 1) and the PQA repulsion (eq. 3) use. A reading is the free distance from the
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
    layout: str = "front"

    def __post_init__(self) -> None:
        _set(self, "n_rays", check.integer(self.n_rays, "sensors.n_rays", lo=1, hi=64))
        _set(self, "fov_deg", check.number(self.fov_deg, "sensors.fov_deg", lo=0, hi=360))
        _positive("sensors", self, "max_range", "d_min", "d_max", "neighbor_range")
        _check(self.d_min < self.d_max, "sensors.d_max", "must exceed sensors.d_min", self.d_max)
        _check(self.d_max <= self.max_range, "sensors.d_max", "must be <= sensors.max_range", self.d_max)
        _set(self, "k_neighbors", check.integer(self.k_neighbors, "sensors.k_neighbors", lo=0, hi=32))
        _set(self, "layout", check.choice(self.layout, "sensors.layout", SENSOR_LAYOUTS))
        if self.layout == "paper":
            _check(self.n_rays == len(PAPER_RAY_ANGLES_DEG), "sensors.n_rays",
                   f"must be {len(PAPER_RAY_ANGLES_DEG)} with sensors.layout 'paper'", self.n_rays)
            _check(self.fov_deg == 180.0, "sensors.fov_deg",
                   "must be 180 with sensors.layout 'paper' (its front rays span the front half)", self.fov_deg)

    @property
    def ray_angles(self) -> tuple[float, ...]:
        """Ray directions relative to the heading, radians, right (negative) to left (positive)."""
        if self.layout == "paper":
            return tuple(math.radians(a) for a in PAPER_RAY_ANGLES_DEG)
        if self.n_rays == 1:
            return (0.0,)
        half = math.radians(self.fov_deg) / 2
        step = 2 * half / (self.n_rays - 1)
        return tuple(-half + i * step for i in range(self.n_rays))

    @property
    def front_rays(self) -> tuple[int, ...]:
        """Indices of the rays within 90 degrees of the heading (the readings eq. 1 and eq. 3 sum over)."""
        return tuple(i for i, a in enumerate(self.ray_angles) if abs(a) <= FRONT_HALF_ANGLE + 1e-9)


@dataclass(frozen=True)
class RewardConfig:
    """Named reward terms and the weights that mix them into the env's scalar reward.

    Terms (all reported per agent in ``infos[agent]["reward_terms"]``):

    * ``static``  -- the paper's eq. (1) over wall/obstacle readings: -1 at or below ``d_min`` or on
      contact, ``-k * sum(1/d_i)`` over the front readings (``sensors.front_rays``) in
      ``(d_min, d_max]`` (``k = d_min / n_front`` so the value stays in [-1, 0]), else 0.
    * ``dynamic`` -- the same form over the front robot readings and neighbour gaps; -1 on robot contact.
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
        w = self.weights
        if isinstance(w, (tuple, list)):  # the (term, weight) pairs a config stores itself
            _check(all(isinstance(p, (tuple, list)) and len(p) == 2 for p in w), "rewards.weights",
                   "must map reward terms to weights", w)
            w = dict(w)
        _check(isinstance(w, Mapping), "rewards.weights", "must map reward terms to weights", w)
        for k in w:
            _check(isinstance(k, str) and k in REWARD_TERMS, "rewards.weights", f"keys must be in {REWARD_TERMS}", k)
        _set(self, "weights", tuple(sorted((k, check.number(x, f"rewards.weights[{k!r}]")) for k, x in w.items())))
        for n in ("arrival", "collision", "step_cost"):
            _set(self, n, check.number(getattr(self, n), f"rewards.{n}"))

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
        _set(self, "name", check.choice(self.name, "scenario.name", SCENARIOS))
        _set(self, "n_agents", check.integer(self.n_agents, "scenario.n_agents", lo=1, hi=MAX_AGENTS))
        if self.start_distance is not None:
            _positive("scenario", self, "start_distance")
        _set(self, "min_start_goal_distance",
             check.number(self.min_start_goal_distance, "scenario.min_start_goal_distance", lo=0))
        _set(self, "clearance", check.number(self.clearance, "scenario.clearance", lo=0))
        _set(self, "lifelong", check.boolean(self.lifelong, "scenario.lifelong"))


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
        for name, cls in _SECTION_TYPES.items():
            _check(isinstance(getattr(self, name), cls), name, f"must be a {cls.__name__} (or a mapping of its "
                   "fields in from_dict / config_from_kwargs)", getattr(self, name))
        _set(self, "max_steps", check.integer(self.max_steps, "max_steps", lo=1, hi=MAX_STEPS))
        _set(self, "crash_ends_period", check.boolean(self.crash_ends_period, "crash_ends_period"))
        w, r, s = self.world, self.robot, self.scenario
        _check(2 * r.radius + s.clearance < math.hypot(w.width, w.height), "scenario.clearance",
               "plus the robot's diameter must be below the arena diagonal", s.clearance)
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
_ALIASES = {"scenario": ("scenario", "name"), "reward_weights": ("rewards", "weights"),
            "sensor_layout": ("sensors", "layout")}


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
