"""State abstraction per behaviour: features of the whole swarm -> one integer state per robot.

Every discretiser is *linear in threshold tests*: its state is ``bias + sum(weight * [column >= t])``
over a list of terms ``(column, t, weight)`` on the named columns of
:class:`~swarmpqa.learning.features.Features`. Bins are half-open (a value falls in bin ``i`` = the
number of edges ``<= value``); a sector of ``m`` centred sectors (sector 0 centred on straight ahead, or
for the heading on the world's +x axis, counting counter-clockwise) is the same kind of sum over the
angle in turns. Because of that form, :class:`StateEncoder` computes the states of all behaviours and
of the coordinator for the whole swarm in one gather, one comparison and one matrix product.

State counts with the defaults of :class:`~swarmpqa.learning.config.LayeredQConfig` (7 rays):

================= ==================================================================== ==========
behaviour         state                                                                states
================= ==================================================================== ==========
static avoidance  7 ranges x 3 bins (<10, <30, beyond) x goal direction 4 (ahead, left, 8,748
                  behind, right); the speed adds a factor per bin when ``speed_edges`` is set
dynamic avoidance nearest robot: none, or 8 bearing sectors x 3 distances (<20, <40,   49
                  beyond) x 2 (closing / receding); with 2 neighbours 49**2 = 2,401
goal approach     8 goal-bearing sectors x 3 distances (<25, <100, beyond)             24
coordinator       static danger 3 (within 60 degrees ahead) x robot danger 3 x 4 goal   36
                  sectors
================= ==================================================================== ==========
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarmpqa.learning import _kernels as _k
from swarmpqa.learning.config import LayeredQConfig
from swarmpqa.learning.features import Features

Term = tuple[str, float, float]  # (column, threshold, weight): adds weight where column >= threshold


def bin_terms(column: str, edges: Sequence[float], weight: float) -> list[Term]:
    """Terms adding ``weight * bin`` with ``bin`` = number of ``edges`` <= the value."""
    return [(column, float(e), float(weight)) for e in edges]


def sector_terms(column: str, n_sectors: int, weight: float) -> list[Term]:
    """Terms adding ``weight * sector`` of an angle in turns, for ``n_sectors`` centred sectors."""
    m = n_sectors
    if m == 1:
        return []
    terms = [(column, (k - 0.5) / m, float(weight)) for k in range(1, m)]
    terms.append((column, (m - 0.5) / m, -float(weight) * (m - 1)))  # the last half-sector is sector 0
    return terms


def sector(turns: np.ndarray, n_sectors: int) -> np.ndarray:
    """Reference: the centred sector of angles given in turns (fractions of a circle)."""
    return np.floor((np.asarray(turns) + 0.5 / n_sectors) % 1.0 * n_sectors).astype(np.int64) % n_sectors


def bins(values: np.ndarray, edges: Sequence[float]) -> np.ndarray:
    """Reference: the bin index of every value, the number of ``edges`` that are ``<= value``."""
    return np.searchsorted(np.asarray(edges, dtype=float), values, side="right").astype(np.int64)


class LinearDiscretiser:
    """A state abstraction given by ``terms`` and ``bias`` (see the module docstring)."""

    name = "discretiser"
    n_states = 1

    def __init__(self) -> None:
        self.terms: list[Term] = []
        self.bias = 0

    def __call__(self, f: Features) -> np.ndarray:
        """``(n,)`` int64 states of the robots described by ``f``."""
        total = np.full(f.n, float(self.bias))
        for column, threshold, weight in self.terms:
            total += weight * (f[column] >= threshold)
        return total.astype(np.int64)

    def describe(self) -> str:
        return f"{self.name}: {self.n_states} states"


class StaticDiscretiser(LinearDiscretiser):
    """Static avoidance: every sonar range binned by ``range_edges``, the robot's direction and its speed.

    state = sum_i bin_i * B**i + B**R * (speed_bin * H + direction_sector), with B range bins, R rays and
    H direction sectors. The direction is the goal bearing relative to the heading (``direction_frame``
    ``goal``) or the world heading (``world``), in ``direction_sectors`` centred sectors.
    """

    name = "static"

    def __init__(self, config: LayeredQConfig, n_rays: int) -> None:
        super().__init__()
        self.edges, self.speed_edges = config.range_edges, config.speed_edges
        self.n_bins, self.n_speed = len(self.edges) + 1, len(self.speed_edges) + 1
        self.frame, self.n_direction, self.n_rays = config.direction_frame, config.direction_sectors, n_rays
        internal = self.n_bins ** n_rays
        for i in range(n_rays):
            self.terms += bin_terms(f"range{i}", self.edges, self.n_bins ** i)
        self.terms += bin_terms("speed", self.speed_edges, internal * self.n_direction)
        column = "goal_turn" if self.frame == "goal" else "heading_turn"
        self.terms += sector_terms(column, self.n_direction, internal)
        self.n_states = internal * self.n_speed * self.n_direction

    def describe(self) -> str:
        return (f"static: {self.n_rays} rays x {self.n_bins} range bins (edges {self.edges}) x speed "
                f"{self.n_speed} x {self.frame} direction {self.n_direction} = {self.n_states} states")


class DynamicDiscretiser(LinearDiscretiser):
    """Dynamic avoidance: the nearest ``dynamic_neighbors`` robots.

    Each neighbour slot is 0 (empty) or ``1 + closing + 2 * (distance_bin + D * sector)``; the state is the
    mixed-radix number of the slots, so ``n_states = (1 + 2 * D * S) ** k``.
    """

    name = "dynamic"

    def __init__(self, config: LayeredQConfig, k_available: int) -> None:
        super().__init__()
        self.k = min(config.dynamic_neighbors, k_available)
        self.n_sectors, self.edges = config.dynamic_sectors, config.dynamic_edges
        self.n_dist = len(self.edges) + 1
        self.base = 1 + self.n_sectors * self.n_dist * 2
        for j in range(self.k):
            radix = self.base ** j
            self.terms += [(f"nb_present{j}", 0.5, radix), (f"nb_closing{j}", 0.5, radix)]
            self.terms += bin_terms(f"nb_dist{j}", self.edges, 2 * radix)
            self.terms += sector_terms(f"nb_turn{j}", self.n_sectors, 2 * self.n_dist * radix)
        self.n_states = self.base ** self.k

    def describe(self) -> str:
        return (f"dynamic: {self.k} nearest robot(s), each none or {self.n_sectors} sectors x {self.n_dist} "
                f"distances (edges {self.edges}) x closing/receding = {self.n_states} states")


class GoalDiscretiser(LinearDiscretiser):
    """Goal approach: goal-bearing sector x goal-distance bin (state = sector * D + bin)."""

    name = "goal"

    def __init__(self, config: LayeredQConfig) -> None:
        super().__init__()
        self.n_sectors, self.edges = config.goal_sectors, config.goal_edges
        self.n_dist = len(self.edges) + 1
        self.terms = bin_terms("goal_dist", self.edges, 1) + sector_terms("goal_turn", self.n_sectors,
                                                                          self.n_dist)
        self.n_states = self.n_sectors * self.n_dist

    def describe(self) -> str:
        return (f"goal: {self.n_sectors} bearing sectors x {self.n_dist} distances (edges {self.edges}) "
                f"= {self.n_states} states")


class CoordinatorDiscretiser(LinearDiscretiser):
    """The coordinator's compact state: ``(static_level * L_r + robot_level) * G + goal_sector``.

    Danger levels count down from the nearest reading's bin: with edges ``(10, 30)`` a static reading
    below 10 is level 2, below 30 level 1, else 0 -- the reading of the rays within
    ``danger_cone_deg`` of the heading (``cone_range``: an obstacle beside the robot is no danger to a
    forward move, and counting it would hand a robot sliding along a wall to static avoidance for good);
    the robot level reads the nearest robot's centre distance against ``dynamic_edges`` the same way (0
    when no robot is sensed).
    """

    name = "coordinator"

    def __init__(self, config: LayeredQConfig) -> None:
        super().__init__()
        self.static_edges, self.dynamic_edges = config.static_danger_edges, config.dynamic_edges
        self.n_static, self.n_dynamic = len(self.static_edges) + 1, len(self.dynamic_edges) + 1
        self.n_goal = config.coordinator_goal_sectors
        w_static, w_robot = self.n_dynamic * self.n_goal, self.n_goal
        # level = (L - 1) - bin: a bias plus negative bin terms
        self.bias = (self.n_static - 1) * w_static + (self.n_dynamic - 1) * w_robot
        self.terms = bin_terms("cone_range", self.static_edges, -w_static)
        self.terms += bin_terms("nb_nearest", self.dynamic_edges, -w_robot)
        self.terms += sector_terms("goal_turn", self.n_goal, 1)
        self.n_states = self.n_static * self.n_dynamic * self.n_goal

    def state_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """``(static_level, robot_level)`` of every coordinator state, each ``(n_states,)``."""
        s = np.arange(self.n_states) // self.n_goal
        return s // self.n_dynamic, s % self.n_dynamic

    def levels(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(static_level, robot_level)`` of the given coordinator states."""
        s = np.asarray(states) // self.n_goal
        return s // self.n_dynamic, s % self.n_dynamic

    def describe(self) -> str:
        return (f"coordinator: static danger {self.n_static} x robot danger {self.n_dynamic} x goal sectors "
                f"{self.n_goal} = {self.n_states} states")


def make_discretiser(behaviour: str, config: LayeredQConfig, n_rays: int, k_neighbors: int) -> LinearDiscretiser:
    """The discretiser of ``behaviour`` (``static``, ``dynamic`` or ``goal``)."""
    if behaviour == "static":
        return StaticDiscretiser(config, n_rays)
    if behaviour == "dynamic":
        return DynamicDiscretiser(config, k_neighbors)
    if behaviour == "goal":
        return GoalDiscretiser(config)
    raise ValueError(f"unknown behaviour {behaviour!r}")


class StateEncoder:
    """All the discretisers at once: ``(n, K)`` states from one gather, one comparison, one product.

    Column ``k`` of the result is ``discretisers[k]``'s state plus ``offsets[k]``.
    """

    def __init__(self, discretisers: Sequence[LinearDiscretiser], offsets: Sequence[int],
                 columns: Mapping[str, int]) -> None:
        terms = [(k, t) for k, d in enumerate(discretisers) for t in d.terms]
        self._cols = np.array([columns[c] for _, (c, _, _) in terms], np.int64)
        self._thresholds = np.array([t for _, (_, t, _) in terms], float)
        self._weights = np.zeros((len(terms), len(discretisers)))
        for i, (k, (_, _, w)) in enumerate(terms):
            self._weights[i, k] = w
        self._bias = np.array([d.bias + o for d, o in zip(discretisers, offsets)], float)
        self._term_col = np.array([k for k, _ in terms], np.int64)  # each term feeds one column
        self._term_weight = np.array([w for _, (_, _, w) in terms], float)

    def __call__(self, f: Features) -> np.ndarray:
        return self.encode(f.values)

    @property
    def integer_valued(self) -> bool:
        """Whether every term weight and bias is an integer the compiled encoder can sum exactly."""
        weights = np.concatenate([self._term_weight, self._bias])
        return bool(np.all(weights == np.round(weights)) and np.all(np.abs(weights) < 2.0**52))

    def kernel_groups(self) -> dict[str, Any]:
        """The encoder's part of the context kernel's ``ContextParams``: the terms that feed one output
        column from one value column with one weight form a group of sorted thresholds (a state column is
        its bias plus, per group, the weight times the number of the group's thresholds at or below the
        value). Needs :attr:`integer_valued`."""
        groups: dict[tuple[int, int, int], list[float]] = {}
        for k, c, t, w in zip(self._term_col.tolist(), self._cols.tolist(), self._thresholds.tolist(),
                              np.round(self._term_weight).astype(np.int64).tolist()):
            groups.setdefault((k, c, w), []).append(t)
        keys = sorted(groups)
        ints = lambda v: np.ascontiguousarray(v, np.int64)  # noqa: E731
        return dict(n_outputs=len(self._bias), n_groups=len(keys), gout=ints([k for k, _, _ in keys]),
                    gcol=ints([c for _, c, _ in keys]), gweight=ints([w for _, _, w in keys]),
                    gstart=ints(np.cumsum([0] + [len(groups[key]) for key in keys])),
                    bias=ints(np.round(self._bias)),
                    thresholds=np.ascontiguousarray([t for key in keys for t in sorted(groups[key])], np.float64))

    def encode(self, values: np.ndarray) -> np.ndarray:
        """The states of a bare ``(n, C)`` feature matrix (one compiled pass, :func:`reference` in numpy)."""
        return _k.encode(values, self._cols, self._thresholds, self._term_col, self._term_weight, self._bias)

    def reference(self, f: Features) -> np.ndarray:
        """The numpy formulation of :meth:`encode` (the same integers)."""
        hits = np.greater_equal(f.values.take(self._cols, axis=1), self._thresholds)
        return (hits.dot(self._weights) + self._bias).astype(np.int64)
