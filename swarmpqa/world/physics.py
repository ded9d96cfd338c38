"""The pymunk world: walls, static obstacles and robot bodies, stepped in physics sub-steps.

A new :class:`PhysicsWorld` (and so a new ``pymunk.Space``) is built on every env reset, so collision
handlers never leak across episodes. Contacts are collected into a per-step :class:`Contacts` record,
never stored on shapes. One control step: every live robot is given its new heading and a velocity of
``step_length`` per time unit, the space is stepped ``n_substeps`` times (dt = 1 / n_substeps), then
velocities are zeroed and one settle sub-step lets the solver push apart what touched, so no robot ends
a step inside an obstacle, a wall or another robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pymunk

from swarmpqa.config import SwarmConfig
from swarmpqa.world.geometry import Obstacle

ROBOT, OBSTACLE, WALL = 1, 2, 3
PARTNER_NAMES = {ROBOT: "robot", OBSTACLE: "obstacle", WALL: "wall"}


@dataclass
class Contacts:
    """Contacts seen during one control step: robot index -> set of (partner kind, partner id)."""

    by_robot: dict[int, set[tuple[int, int]]] = field(default_factory=dict)

    def add(self, robot: int, kind: int, ident: int) -> None:
        self.by_robot.setdefault(robot, set()).add((kind, ident))

    def events(self, robot: int) -> list[dict]:
        """The robot's contacts as event dicts, sorted for determinism."""
        return [{"partner": PARTNER_NAMES[k], "partner_id": i} for k, i in sorted(self.by_robot.get(robot, ()))]


class PhysicsWorld:
    """Robots and static geometry in one pymunk ``Space``.

    Robot ``i`` of the env is body ``i`` here. Positions and headings live in the numpy arrays
    :attr:`positions` and :attr:`headings`, synchronised after every step.
    """

    def __init__(self, config: SwarmConfig, obstacles: list[Obstacle], positions: np.ndarray,
                 headings: np.ndarray) -> None:
        self.config = config
        self.obstacles = list(obstacles)
        w, h = config.world.width, config.world.height
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.collision_slop = 0.01
        space.collision_bias = 1e-6  # resolve ~all remaining overlap within a sub-step
        space.iterations = 10
        self.space = space
        self._owner: dict[pymunk.Shape, tuple[int, int]] = {}
        static = space.static_body
        # walls: thick segments just outside the arena
        t = 10.0
        for i, (a, b) in enumerate([((-t, -t), (w + t, -t)), ((w + t, -t), (w + t, h + t)),
                                    ((w + t, h + t), (-t, h + t)), ((-t, h + t), (-t, -t))]):
            seg = pymunk.Segment(static, a, b, t)
            seg.collision_type = WALL
            seg.friction = 0.0
            space.add(seg)
            self._owner[seg] = (WALL, i)
        for j, ob in enumerate(self.obstacles):
            if ob.vertices is None:
                shape = pymunk.Circle(static, ob.radius, ob.center)
            else:
                shape = pymunk.Poly(static, ob.vertices, radius=0.0)
            shape.collision_type = OBSTACLE
            shape.friction = 0.0
            space.add(shape)
            self._owner[shape] = (OBSTACLE, j)
        self.bodies: list[pymunk.Body] = []
        r = config.robot.radius
        for i, (p, a) in enumerate(zip(positions, headings)):
            body = pymunk.Body(1.0, float("inf"))
            body.position = (float(p[0]), float(p[1]))
            body.angle = float(a)
            shape = pymunk.Circle(body, r)
            shape.collision_type = ROBOT
            shape.friction = 0.0
            shape.elasticity = 0.0
            space.add(body, shape)
            self._owner[shape] = (ROBOT, i)
            self.bodies.append(body)
        self.in_space = np.ones(len(self.bodies), bool)
        self.positions = np.array(positions, dtype=float).reshape(-1, 2)
        self.headings = np.array(headings, dtype=float).reshape(-1)
        self._contacts = Contacts()
        space.on_collision(ROBOT, None, pre_solve=self._on_contact)

    # ------------------------------------------------------------------ contacts
    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        a, b = arbiter.shapes
        ka, ia = self._owner[a]
        kb, ib = self._owner[b]
        if ka == ROBOT:
            self._contacts.add(ia, kb, ib)
        if kb == ROBOT:
            self._contacts.add(ib, ka, ia)

    # ------------------------------------------------------------------ stepping
    def step(self, moving: np.ndarray, new_headings: np.ndarray) -> Contacts:
        """Turn the robots ``moving`` (indices) to ``new_headings`` and move them one step forward."""
        self._contacts = Contacts()
        cfg = self.config.robot
        speed = cfg.step_length
        bodies = self.bodies
        self.headings[moving] = new_headings
        vx = speed * np.cos(new_headings)
        vy = speed * np.sin(new_headings)
        for k, i in enumerate(moving.tolist()):
            b = bodies[i]
            b.angle = float(new_headings[k])
            b.velocity = (float(vx[k]), float(vy[k]))
        dt = 1.0 / cfg.n_substeps
        for _ in range(cfg.n_substeps):
            self.space.step(dt)
        for i in moving.tolist():
            bodies[i].velocity = (0.0, 0.0)
        self.space.step(dt)  # settle: resolve residual overlap with zero commanded velocity
        for i in np.flatnonzero(self.in_space).tolist():
            b = bodies[i]
            b.velocity = (0.0, 0.0)
            p = b.position
            self.positions[i, 0] = p.x
            self.positions[i, 1] = p.y
        return self._contacts

    def remove(self, index: int) -> None:
        """Take robot ``index`` out of the space (it finished its period); its last pose is kept."""
        if self.in_space[index]:
            body = self.bodies[index]
            self.space.remove(body, *body.shapes)
            self.in_space[index] = False

    def teleport(self, index: int, position: np.ndarray) -> None:
        """Move robot ``index`` to ``position`` (lifelong goals and tests); updates the array too."""
        self.bodies[index].position = (float(position[0]), float(position[1]))
        self.positions[index] = position
        self.space.reindex_shapes_for_body(self.bodies[index])
