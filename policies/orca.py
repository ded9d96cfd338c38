"""ORCA (optimal reciprocal collision avoidance) through the maintained ``pyrvo`` bindings of RVO2.

**A privileged baseline.** Unlike the learners and :mod:`policies.apf`, ORCA does not use the
observation: it reads the true robot states (``env.positions``, ``env.velocities``, ``env.goals``,
``env.headings``), the obstacle polygons (``env.world.obstacles``; circles become circumscribed
polygons, the arena walls four boxes just outside it) and, for guidance, the env's free-space grid
(``env.free``). Report it as an upper reference, not as a peer of the observation-only policies.

Each step every live robot gets a preferred velocity of speed ``step_length`` (less near the goal)
pointing either straight at its goal (``guidance="straight"``: plain ORCA, which stalls behind
obstacles like any local planner) or, by default (``guidance="path"``), down the env's shortest-path
distance field (``env.free.distance_field(goal)``, the grid of the A* reference): the usual pairing of
ORCA with a global planner in crowd simulation. RVO2 computes the ORCA velocities of all robots at
once, and each is mapped to the nearest discrete action *in velocity space*: action ``i`` moves the
robot by ``step_length`` along ``heading + turn_angles[i]``.

The robot can neither slow down nor turn more than the action table allows, so the nearest action
may be unsafe even when ORCA's velocity is not. Actions are therefore skipped (while a safe one is
left) when the move's middle or end comes within the ORCA radius of an obstacle edge (RVO2's own
``query_visibility`` ignores the radius near edges, so it is not used), or ends within twice that
radius of another robot: of its already chosen move (robots are resolved in order) or else of its
ORCA-predicted place. The RVO2 simulator is rebuilt on every :meth:`ORCAPolicy.reset` (the obstacles
change per map) and lazily when the obstacle list changes. Needs the ``orca`` extra
(``pip install -e '.[orca]'``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from policies.common import check_config, env_config, live_only, save_config, turn_angles, unwrap
from swarmpqa import validation as check
from swarmpqa.policy import PolicyBase

try:
    import pyrvo
except ImportError as err:  # pragma: no cover - exercised only without the extra
    raise ImportError("policies.orca needs the 'pyrvo' package: pip install -e '.[orca]'") from err


@dataclass(frozen=True)
class ORCAConfig:
    """RVO2 parameters, in world units and control steps (``None`` = derived from the env config).

    ``neighbor_dist`` defaults to the sensors' ``neighbor_range``, ``radius`` to the robot radius plus
    ``d_min`` (a small safety skin), ``max_speed`` to ``step_length``; ``circle_sides`` is the polygon
    resolution of circular obstacles.
    """

    neighbor_dist: float | None = None
    max_neighbors: int = 10
    time_horizon: float = 8.0
    time_horizon_obst: float = 4.0
    radius: float | None = None
    max_speed: float | None = None
    circle_sides: int = 12
    wall_thickness: float = 20.0
    guidance: str = "path"
    lookahead: int = 3              # path-grid cells scanned around the robot for the next waypoint

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        for name in ("neighbor_dist", "radius", "max_speed"):
            if getattr(self, name) is not None:
                put(name, check.number(getattr(self, name), f"orca.{name}", lo=0, lo_open=True))
        for name in ("time_horizon", "time_horizon_obst", "wall_thickness"):
            put(name, check.number(getattr(self, name), f"orca.{name}", lo=0, lo_open=True))
        put("guidance", check.choice(self.guidance, "orca.guidance", ("path", "straight")))
        for name, lo, hi in (("max_neighbors", 1, 1024), ("circle_sides", 3, 256), ("lookahead", 1, 64)):
            put(name, check.integer(getattr(self, name), f"orca.{name}", lo=lo, hi=hi))

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> ORCAConfig:
        return check.from_options(cls, "orca", options)


def _ccw(poly: np.ndarray) -> np.ndarray:
    """``poly`` (m, 2) in counter-clockwise order (RVO2's convention for solid obstacles)."""
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    return poly if area > 0 else poly[::-1]


def obstacle_polygons(obstacles: list[Any], width: float, height: float, circle_sides: int = 12,
                      wall: float = 20.0) -> list[np.ndarray]:
    """Every obstacle as a CCW ``(m, 2)`` polygon, plus four wall boxes just outside the arena."""
    polys = []
    for ob in obstacles:
        if getattr(ob, "vertices", None) is not None:
            poly = np.asarray(ob.vertices, dtype=float)
        else:  # a circle: circumscribe it so the polygon never under-approximates it
            t = np.linspace(0.0, 2 * np.pi, circle_sides, endpoint=False)
            r = float(ob.radius) / math.cos(math.pi / circle_sides)
            poly = np.stack([ob.center[0] + r * np.cos(t), ob.center[1] + r * np.sin(t)], axis=1)
        polys.append(_ccw(poly))
    w, h, t = float(width), float(height), float(wall)
    for x0, y0, x1, y1 in ((-t, -t, 0, h + t), (w, -t, w + t, h + t), (0, -t, w, 0), (0, h, w, h + t)):
        polys.append(np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=float))
    return polys


def _segment_distances(points: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Distance from each point ``(..., 2)`` to each segment of ``edges`` ``(E, 2, 2)``: ``(..., E)``."""
    a, b = edges[:, 0], edges[:, 1]                                            # (E, 2)
    ab = b - a
    rel = points[..., None, :] - a                                             # (..., E, 2)
    t = np.clip((rel * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * ab, axis=-1)


def _edge_distance(points: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Distance from each point ``(..., 2)`` to the nearest of the segments ``edges`` ``(E, 2, 2)``."""
    return _segment_distances(points, edges).min(axis=-1)


class ORCAPolicy(PolicyBase):
    """ORCA for every live robot of one env (see the module docstring). Deterministic; seed is a no-op."""

    def __init__(self, env: Any, config: ORCAConfig | None = None) -> None:
        self.env = env
        self.config = config or ORCAConfig()
        cfg = env_config(env)
        c = self.config
        self.turn = turn_angles(env)                                           # (A,)
        self.step_length = float(cfg.robot.step_length)
        self.goal_radius = float(cfg.robot.goal_radius)
        self.robot_radius = float(cfg.robot.radius)
        self.width, self.height = float(cfg.world.width), float(cfg.world.height)
        self.neighbor_dist = float(c.neighbor_dist or cfg.sensors.neighbor_range)
        self.radius = float(c.radius or cfg.robot.radius + cfg.sensors.d_min)
        self.max_speed = float(c.max_speed or cfg.robot.step_length)
        self.n_robots = len(unwrap(env).possible_agents)
        self._sim: Any = None
        self._signature: tuple | None = None

    def seed(self, seed: int | None) -> None:
        return None

    # ------------------------------------------------------------------------------- RVO2 world
    def _obstacles(self) -> list[Any]:
        world = getattr(unwrap(self.env), "world", None)
        return list(getattr(world, "obstacles", None) or [])

    def _build(self) -> None:
        obstacles = self._obstacles()
        c = self.config
        sim = pyrvo.RVOSimulator(1.0, self.neighbor_dist, c.max_neighbors, c.time_horizon,
                                 c.time_horizon_obst, self.radius, self.max_speed)
        polys = obstacle_polygons(obstacles, self.width, self.height, c.circle_sides, c.wall_thickness)
        for poly in polys:
            sim.add_obstacle([tuple(map(float, v)) for v in poly])
        sim.process_obstacles()
        # one RVO2 agent per robot for the whole episode, moved each step: pyrvo's clear_agents leaves
        # dangling agent pointers in RVO2's kd-tree (it only ever appends), so agents are never removed
        for k in range(self.n_robots):
            sim.add_agent(self._parking(k), self.neighbor_dist, c.max_neighbors, c.time_horizon,
                          c.time_horizon_obst, self.radius, self.max_speed, (0.0, 0.0))
        self._sim, self._signature = sim, self._signature_of(obstacles)
        # every polygon side as a segment, (E, 2, 2), for the safety check of the discrete moves
        self._edges = np.concatenate([np.stack([q, np.roll(q, -1, axis=0)], axis=1) for q in polys])

    @staticmethod
    def _signature_of(obstacles: list[Any]) -> tuple:
        return (len(obstacles),) + tuple(tuple(map(float, ob.center)) for ob in obstacles[:3])

    def reset(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> None:
        self._build()

    # ------------------------------------------------------------------------------- control
    def velocities(self, agents: list[str]) -> np.ndarray:
        """ORCA's new velocity (world frame, units per step) for each of ``agents``: ``(n, 2)``."""
        if self._sim is None or self._signature != self._signature_of(self._obstacles()):
            self._build()
        base = unwrap(self.env)
        idx = np.array([base.agent_index[a] for a in agents], dtype=int)
        pos = np.asarray(base.positions, dtype=float)[idx]                     # (n, 2)
        vel = np.asarray(base.velocities, dtype=float)[idx]                    # (n, 2)
        goal = np.asarray(base.goals, dtype=float)[idx]                        # (n, 2)
        to_goal = goal - pos
        dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
        way = self._waypoints(pos, goal) if self.config.guidance == "path" else to_goal
        norm = np.linalg.norm(way, axis=1, keepdims=True)
        pref = way / np.maximum(norm, 1e-9) * np.minimum(dist, self.max_speed)
        sim, live = self._sim, set(idx.tolist())
        for k in range(self.n_robots):  # finished robots wait far outside, out of everyone's range
            if k not in live:
                sim.set_agent_position(k, self._parking(k))
                sim.set_agent_velocity(k, (0.0, 0.0))
                sim.set_agent_pref_velocity(k, (0.0, 0.0))
        for k, p, v, q in zip(idx.tolist(), pos, vel, pref):
            sim.set_agent_position(k, (float(p[0]), float(p[1])))
            sim.set_agent_velocity(k, (float(v[0]), float(v[1])))
            sim.set_agent_pref_velocity(k, (float(q[0]), float(q[1])))
        sim.do_step()
        out = np.empty((len(agents), 2))
        for i, k in enumerate(idx.tolist()):
            v = sim.get_agent_velocity(k)
            out[i] = (v.x, v.y)
        return out

    def _parking(self, k: int) -> tuple[float, float]:
        """Where robot ``k``'s RVO2 agent waits while it is not live: far apart from everything."""
        return (-1e5 - 10 * self.neighbor_dist * k, -1e5)

    def _waypoints(self, pos: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Direction ``(n, 2)`` to the lowest-distance path cell within ``lookahead`` cells of each robot.

        Falls back to the straight line where the env has no free-space grid, where the goal is within
        ``lookahead`` cells, or where no nearby cell has a finite distance.
        """
        free = getattr(unwrap(self.env), "free", None)
        out = goal - pos
        if free is None:
            return out
        k, grid = self.config.lookahead, free.grid
        rows, cols = grid.index(pos)
        for i in range(len(pos)):
            if np.linalg.norm(out[i]) <= k * grid.cell:
                continue
            field = free.distance_field(goal[i])
            r0, c0 = max(int(rows[i]) - k, 0), max(int(cols[i]) - k, 0)
            win = field[r0:int(rows[i]) + k + 1, c0:int(cols[i]) + k + 1]
            if not np.isfinite(win).any():
                continue
            r, c = np.unravel_index(int(np.argmin(win)), win.shape)
            out[i] = ((c0 + c + 0.5) * grid.cell - pos[i, 0], (r0 + r + 0.5) * grid.cell - pos[i, 1])
        return out

    def _clear_of_obstacles(self, pos: np.ndarray, moves: np.ndarray) -> np.ndarray:
        """``(n, A)`` bool: the move's middle and end keep the ORCA radius from every obstacle edge.

        A move is at most ``step_length`` long, so only edges within ``radius + step_length`` of the
        robot now can be hit; the others are skipped.
        """
        n, n_act = moves.shape[:2]
        ok = np.ones((n, n_act), dtype=bool)
        now = _segment_distances(pos, self._edges)                             # (n, E)
        near = now < self.radius + self.step_length
        for i in np.flatnonzero(near.any(axis=1)):
            probes = pos[i] + np.concatenate([moves[i], moves[i] / 2])          # (2A, 2)
            d = _segment_distances(probes, self._edges[near[i]]).min(axis=1)
            ok[i] = (d[:n_act] >= self.radius) & (d[n_act:] >= self.radius)
        return ok

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> dict[str, int]:
        agents = list(live_only(self.env, observations))
        if not agents:
            return {}
        base = unwrap(self.env)
        v = self.velocities(agents)                                            # (n, 2)
        idx = [base.agent_index[a] for a in agents]
        pos = np.asarray(base.positions, dtype=float)[idx]                     # (n, 2)
        heading = np.asarray(base.headings, dtype=float)[idx]
        ang = heading[:, None] + self.turn[None, :]                            # (n, A)
        moves = self.step_length * np.stack([np.cos(ang), np.sin(ang)], axis=2)  # (n, A, 2)
        err = np.linalg.norm(moves - v[:, None, :], axis=2)                    # (n, A)
        end = pos[:, None, :] + moves                                          # (n, A, 2)
        ok = self._clear_of_obstacles(pos, moves)
        # robots in turn: against the moves already chosen, and the others' ORCA-predicted places
        others = pos + v                                                       # (n, 2)
        choice = np.empty(len(agents), dtype=int)
        for i in range(len(agents)):
            gap = np.linalg.norm(end[i][:, None, :] - others[None, :, :], axis=2)  # (A, n)
            gap[:, i] = np.inf
            safe = ok[i] & (gap >= 2 * self.radius).all(axis=1)
            if not safe.any():
                safe = ok[i] if ok[i].any() else np.ones_like(safe)
            choice[i] = int(np.argmin(np.where(safe, err[i], np.inf)))
            others[i] = end[i, choice[i]]
        return {a: int(k) for a, k in zip(agents, choice)}

    def save(self, path: str | Path) -> None:
        save_config(path, "orca", self.config)

    def load(self, path: str | Path) -> None:
        """Read the gains written by :meth:`save`; they must match this policy's (it learns nothing)."""
        check_config(path, "orca", self.config)


def make(env: Any, seed: int | None = None, **options: Any) -> ORCAPolicy:
    """Build an :class:`ORCAPolicy` bound to ``env`` (it reads that env's state every step)."""
    return ORCAPolicy(env, ORCAConfig.from_options(options))
