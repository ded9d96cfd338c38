"""State abstraction per behaviour: features of the whole swarm -> one integer state per robot.

Each discretiser maps :class:`~swarmpqa.learning.features.Features` of ``n`` robots to an ``(n,)`` int64
array in ``[0, n_states)`` with a few vectorised operations (no per-robot Python). Bins are half-open:
a value ``v`` falls in bin ``i`` = the number of edges ``<= v``. Angle sectors are centred: sector 0 is
centred on straight ahead (or, for the heading, on the world's +x axis) and sectors count
counter-clockwise (to the left).

State counts with the defaults of :class:`~swarmpqa.learning.config.LayeredQConfig` (7 rays):

================= ==================================================================== ==========
behaviour         state                                                                states
================= ==================================================================== ==========
static avoidance  7 ranges x 3 bins (<10, <30, beyond) x speed 2 x heading 4           17,496
dynamic avoidance nearest robot: none, or 8 bearing sectors x 3 distances x 2          49
                  (closing / receding); per extra neighbour the count is raised to a
                  power (2 neighbours: 2,401)
goal approach     8 goal-bearing sectors x 3 distances (<25, <100, beyond)             24
coordinator       static danger 3 x robot danger 3 x 4 goal sectors                    36
================= ==================================================================== ==========
"""

from __future__ import annotations

import math

import numpy as np

from swarmpqa.learning.config import LayeredQConfig
from swarmpqa.learning.features import Features


def sector(angle: np.ndarray, n_sectors: int) -> np.ndarray:
    """Index of the centred sector (of ``n_sectors`` equal ones) that each angle (radians) falls in."""
    if n_sectors == 1:
        return np.zeros(np.shape(angle), np.int64)
    turns = np.asarray(angle) * (1.0 / (2 * math.pi)) + 0.5 / n_sectors
    return (np.floor(turns * n_sectors).astype(np.int64)) % n_sectors


def bins(values: np.ndarray, edges: tuple[float, ...]) -> np.ndarray:
    """Bin index of every value: the number of ``edges`` that are ``<= value``."""
    return np.searchsorted(np.asarray(edges), values, side="right").astype(np.int64)


class StaticDiscretiser:
    """Static avoidance: every sonar range binned by ``range_edges`` plus speed and world heading.

    state = sum_i bin_i * B**i + B**R * (speed_bin * H + heading_sector), with B range bins, R rays,
    H heading sectors. Rays that hit a robot read as clear (see :mod:`swarmpqa.learning.features`).
    """

    name = "static"

    def __init__(self, config: LayeredQConfig, n_rays: int) -> None:
        self.edges = config.range_edges
        self.speed_edges = config.speed_edges
        self.n_bins = len(self.edges) + 1
        self.n_speed = len(self.speed_edges) + 1
        self.n_heading = config.heading_bins
        self.n_rays = n_rays
        self._radix = self.n_bins ** np.arange(n_rays, dtype=np.int64)  # (R,)
        self._internal = self.n_bins ** n_rays
        self.n_states = self._internal * self.n_speed * self.n_heading

    def __call__(self, f: Features) -> np.ndarray:
        ray_bins = bins(f.ranges, self.edges)  # (n, R)
        internal = bins(f.speed, self.speed_edges) * self.n_heading + sector(f.heading, self.n_heading)
        return ray_bins @ self._radix + internal * self._internal

    def describe(self) -> str:
        return (f"static: {self.n_rays} rays x {self.n_bins} range bins (edges {self.edges}) x speed "
                f"{self.n_speed} x heading {self.n_heading} = {self.n_states} states")


class DynamicDiscretiser:
    """Dynamic avoidance: the nearest ``dynamic_neighbors`` robots.

    Each neighbour slot is 0 (empty) or ``1 + (sector * D + distance_bin) * 2 + closing``; the state is
    the mixed-radix number of the slots, so ``n_states = (1 + S * D * 2) ** k``.
    """

    name = "dynamic"

    def __init__(self, config: LayeredQConfig, k_available: int) -> None:
        self.k = min(config.dynamic_neighbors, k_available)
        self.n_sectors = config.dynamic_sectors
        self.edges = config.dynamic_edges
        self.n_dist = len(self.edges) + 1
        self.base = 1 + self.n_sectors * self.n_dist * 2
        self._radix = self.base ** np.arange(self.k, dtype=np.int64)
        self.n_states = self.base ** self.k

    def __call__(self, f: Features) -> np.ndarray:
        k = self.k
        if k == 0:
            return np.zeros(f.n, np.int64)
        cell = sector(f.nb_bearing[:, :k], self.n_sectors) * self.n_dist + bins(f.nb_dist[:, :k], self.edges)
        code = cell * 2 + f.nb_closing[:, :k] + 1
        code *= f.nb_mask[:, :k]
        return code @ self._radix

    def describe(self) -> str:
        return (f"dynamic: {self.k} nearest robot(s), each none or {self.n_sectors} sectors x {self.n_dist} "
                f"distances (edges {self.edges}) x closing/receding = {self.n_states} states")


class GoalDiscretiser:
    """Goal approach: goal-bearing sector x goal-distance bin."""

    name = "goal"

    def __init__(self, config: LayeredQConfig) -> None:
        self.n_sectors = config.goal_sectors
        self.edges = config.goal_edges
        self.n_dist = len(self.edges) + 1
        self.n_states = self.n_sectors * self.n_dist

    def __call__(self, f: Features) -> np.ndarray:
        return sector(f.goal_bearing, self.n_sectors) * self.n_dist + bins(f.goal_dist, self.edges)

    def describe(self) -> str:
        return (f"goal: {self.n_sectors} bearing sectors x {self.n_dist} distances (edges {self.edges}) "
                f"= {self.n_states} states")


class CoordinatorDiscretiser:
    """The coordinator's compact state: static danger x robot danger x goal sector.

    Danger levels count down from the nearest reading's bin: with edges ``(10, 30)`` a static reading
    below 10 is level 2, below 30 level 1, else 0; the robot level reads the nearest robot's centre
    distance against ``dynamic_edges`` the same way (0 when no robot is sensed).
    """

    name = "coordinator"

    def __init__(self, config: LayeredQConfig) -> None:
        self.static_edges = config.static_danger_edges
        self.dynamic_edges = config.dynamic_edges
        self.n_static = len(self.static_edges) + 1
        self.n_dynamic = len(self.dynamic_edges) + 1
        self.n_goal = config.coordinator_goal_sectors
        self.n_states = self.n_static * self.n_dynamic * self.n_goal

    def state_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """``(static_level, robot_level)`` of every coordinator state, each ``(n_states,)``."""
        s = np.arange(self.n_states) // self.n_goal
        return s // self.n_dynamic, s % self.n_dynamic

    def levels(self, f: Features) -> tuple[np.ndarray, np.ndarray]:
        """``(static_level, robot_level)``, each ``(n,)`` int64, 0 = no danger."""
        static = (self.n_static - 1) - bins(f.ranges.min(axis=1), self.static_edges)
        if f.nb_dist.shape[1]:
            dyn = (self.n_dynamic - 1) - bins(f.nb_dist[:, 0], self.dynamic_edges)
            dyn *= f.nb_mask[:, 0]
        else:
            dyn = np.zeros(f.n, np.int64)
        return static, dyn

    def __call__(self, f: Features, levels: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        static, dyn = levels if levels is not None else self.levels(f)
        return (static * self.n_dynamic + dyn) * self.n_goal + sector(f.goal_bearing, self.n_goal)

    def describe(self) -> str:
        return (f"coordinator: static danger {self.n_static} x robot danger {self.n_dynamic} x goal sectors "
                f"{self.n_goal} = {self.n_states} states")


def make_discretiser(behaviour: str, config: LayeredQConfig, n_rays: int, k_neighbors: int):
    """The discretiser of ``behaviour`` (``static``, ``dynamic`` or ``goal``)."""
    if behaviour == "static":
        return StaticDiscretiser(config, n_rays)
    if behaviour == "dynamic":
        return DynamicDiscretiser(config, k_neighbors)
    if behaviour == "goal":
        return GoalDiscretiser(config)
    raise ValueError(f"unknown behaviour {behaviour!r}")
