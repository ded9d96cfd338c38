"""The pymunk world: walls, static obstacles and robot bodies, stepped in physics sub-steps.

A new :class:`PhysicsWorld` (and so a new ``pymunk.Space``) is built on every env reset, so nothing
leaks across episodes; on a kept map (``previous``) it takes the previous world's pymunk bodies and
shapes over into its new space, in the order a new build adds them, with the robots reset to a new
body's state -- the same space as a new build (chipmunk numbers shapes by the order a space receives
them), without the Python cost of making ~50 pymunk objects; the moves (and a finished robot's removal)
are chipmunk's own calls, with pymunk's records of which object is in which space kept as its
``Space.add`` / ``Space.remove`` keep them, but without their per-object checks.

The step itself runs compiled (:mod:`swarmpqa.world._solver`, one call for every world of a batch that
steps), calling chipmunk through pymunk's own C functions; this class builds the space, keeps its pymunk
objects alive and hands the kernel their addresses (:attr:`addresses`).

Contacts are collected into a per-step :class:`Contacts` record, never stored on shapes: the space's
contact list is read after every sub-step (no Python collision callbacks); every wall and obstacle sits
on its own static body, so the body ids name the partner.

One control step: every live robot gets its new heading and a velocity of ``step_length`` per time
unit, the space is stepped ``n_substeps`` times (dt = 1 / n_substeps), then velocities are zeroed and
settle sub-steps let the solver push apart what touched until no contact overlaps by more than
``SETTLE_TOLERANCE`` (at most ``MAX_SETTLE`` of them), so no robot ends a step inside an obstacle, a wall
or another robot. One settle step is not enough in a wedge (a robot squeezed between a wall and an
obstacle): chipmunk applies a step's overlap correction in the next step's position update, and a push
out of one shape can land the robot in the other, which that step's collision pass has not seen yet.

The space keeps contacts for one step only (``collision_persistence = 1``): chipmunk's cached arbiter
set, which the batch API reads, otherwise still lists pairs that separated up to two steps ago, and
they would be reported as contacts of a step in which nothing touched.
"""

from __future__ import annotations

import operator
import weakref
from dataclasses import dataclass, field

import numpy as np
import pymunk
from pymunk._chipmunk import lib as _cp

from swarmpqa._records import plain
from swarmpqa.codes import OBSTACLE, PARTNER_NAMES, ROBOT, WALL
from swarmpqa.config import SwarmConfig
from swarmpqa.world import _solver
from swarmpqa.world.geometry import Obstacle

SETTLE_TOLERANCE = 0.05  # largest overlap (world units) a settled step may leave
MAX_SETTLE = 12  # settle sub-steps at most per control step
_probe = pymunk.Circle(pymunk.Body(1.0, 1.0), 1.0)
_DEFAULT_FRICTIONLESS = _probe.friction == 0.0 and _probe.elasticity == 0.0
del _probe


def _frictionless(shape: pymunk.Shape) -> None:
    """Zero friction and elasticity: pymunk's defaults, so set only where they are not (each set costs a
    Python attribute call and leaves the shape as it was)."""
    if not _DEFAULT_FRICTIONLESS:
        shape.friction = 0.0
        shape.elasticity = 0.0


@dataclass
class Contacts:
    """Contacts seen during one control step: robot index -> set of (partner kind, partner id)."""

    by_robot: dict[int, set[tuple[int, int]]] = field(default_factory=dict)

    def add(self, robot: int, kind: int, ident: int) -> None:
        self.by_robot.setdefault(robot, set()).add((kind, ident))

    @classmethod
    def from_pairs(cls, pairs: np.ndarray, n: int, world: int = 0) -> Contacts:
        """The contacts of ``world`` among a step's (slot, partner kind, partner id) rows (``n`` robots
        per world; slot ``s`` is robot ``s - world * n``)."""
        contacts = cls()
        for s, kind, ident in pairs[(pairs[:, 0] // n) == world].tolist() if len(pairs) else ():
            contacts.add(s - world * n, kind, ident)
        return contacts

    def events(self, robot: int) -> list[dict]:
        """The robot's contacts as event dicts, sorted for determinism."""
        return [{"partner": PARTNER_NAMES[k], "partner_id": i} for k, i in sorted(self.by_robot.get(robot, ()))]


class PhysicsWorld:
    """Robots and static geometry in one pymunk ``Space``.

    Robot ``i`` of the env is body ``i`` here. Positions and headings live in the numpy arrays
    :attr:`positions` and :attr:`headings`, synchronised after every step. ``previous`` (optional) is the
    world this one replaces on the same map (the same obstacle objects and robot count): its pymunk objects
    move into the new space, and it must not be stepped again.
    """

    def __init__(self, config: SwarmConfig, obstacles: list[Obstacle], positions: np.ndarray,
                 headings: np.ndarray, previous: PhysicsWorld | None = None) -> None:
        self.config = config
        self.obstacles = list(obstacles)
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.collision_slop = 0.01
        space.collision_bias = 1e-6  # resolve ~all remaining overlap within a sub-step
        space.iterations = 10
        space.collision_persistence = 1  # the arbiter list then holds only this step's contacts
        self.space = space
        # every wall and obstacle sits on its own static body, so a contact's body ids name its partner
        self._owner: dict[int, tuple[int, int]] = {}
        reuse = previous is not None and len(previous.bodies) == len(positions) and \
            len(previous.obstacles) == len(self.obstacles) and all(map(operator.is_, previous.obstacles, obstacles)) \
            and bool(previous.space._shapes)  # (a world already replaced holds nothing to take over)
        if reuse:
            self._statics, self.bodies, self.shapes = previous._statics, list(previous.bodies), list(previous.shapes)
            self._take_over(previous, positions, headings)
            self._owner = dict(previous._owner)  # the same bodies: the same owners
        else:
            self._statics = self._add_statics()
            self.bodies, self.shapes = [], []
            for i, (p, a) in enumerate(zip(positions, headings)):
                body, shape = self._new_robot()
                body.position = (float(p[0]), float(p[1]))
                body.angle = float(a)
                space.add(body, shape)
                self._owner[body.id] = (ROBOT, i)
                self.bodies.append(body)
                self.shapes.append(shape)
        self.in_space = np.ones(len(self.bodies), bool)
        # robots are dynamic bodies of mass 1 and infinite moment, the rest static: what pymunk's
        # Space.step would check before its first step holds, and the kernel steps chipmunk directly
        space._bodies_to_check.clear()
        self.positions = np.array(positions, dtype=float).reshape(-1, 2)
        self.headings = np.array(headings, dtype=float).reshape(-1)
        here = np.array([_solver.address(space._space)], np.int64)
        if reuse:  # the same bodies in the same order: only the space is new
            self.addresses = previous.addresses._replace(space=here)
            self._handover = previous._handover
        else:
            statics = [(ident, kind, index) for ident, (kind, index) in self._owner.items() if kind != ROBOT]
            self.addresses = _solver.Bodies(
                space=here,
                body=np.array([_solver.address(b._body) for b in self.bodies], np.int64),
                ident=np.array([b.id for b in self.bodies], np.uint64),
                static_ident=np.array([[x for x, _, _ in statics]], np.uint64),
                static_kind=np.array([[k for _, k, _ in statics]], np.int64),
                static_index=np.array([[j for _, _, j in statics]], np.int64))
            self._handover = plain(_solver.Handover(
                static_body=np.array([_solver.address(b._body) for b, _ in self._statics], np.int64),
                static_shape=np.array([_solver.address(sh._shape) for _, sh in self._statics], np.int64),
                body=self.addresses.body,
                shape=np.array([_solver.address(sh._shape) for sh in self.shapes], np.int64)))
        self._params = previous._params if reuse and previous.config is config else plain(_solver.params(
            len(self.bodies), config.robot.step_length, config.robot.n_substeps, SETTLE_TOLERANCE, MAX_SETTLE))

    def _add_statics(self) -> list[tuple[pymunk.Body, pymunk.Shape]]:
        """The four walls and the obstacles, each on a new static body, added to the space in that order."""
        w, h = self.config.world.width, self.config.world.height
        t = 10.0
        made = []
        for i, (a, b) in enumerate([((-t, -t), (w + t, -t)), ((w + t, -t), (w + t, h + t)),
                                    ((w + t, h + t), (-t, h + t)), ((-t, h + t), (-t, -t))]):
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
            made.append((body, pymunk.Segment(body, a, b, t), WALL, i))
        for j, ob in enumerate(self.obstacles):
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
            shape = pymunk.Circle(body, ob.radius, ob.center) if ob.vertices is None else \
                pymunk.Poly(body, ob.vertices, radius=0.0)
            made.append((body, shape, OBSTACLE, j))
        for body, shape, kind, index in made:
            _frictionless(shape)
            self.space.add(body, shape)
            self._owner[body.id] = (kind, index)
        return [(body, shape) for body, shape, _, _ in made]

    def _take_over(self, previous: PhysicsWorld, positions: np.ndarray, headings: np.ndarray) -> None:
        """The previous world's walls, obstacles and robots moved into this space (the same map): the
        chipmunk calls of pymunk's ``previous.space.remove`` and ``self.space.add`` in the order a new build
        makes them, each robot reset to a new body's state and posed, in one compiled call
        (:func:`swarmpqa.world._solver.take_over`) -- so the space is the one a new build makes; the two
        ``Space`` objects' records (their object sets, each object's space) are left as those calls leave
        them, without pymunk's per-object checks and property calls."""
        old, new = previous.space, self.space
        _solver.take_over(_solver.address(old._space), _solver.address(new._space), previous._handover,
                          previous.in_space, np.asarray(positions, float).reshape(-1, 2),
                          np.asarray(headings, float).reshape(-1), _solver.MEMBERSHIP, _solver.CHIPMUNK.set_body,
                          _solver.scratch(), previous._params)
        ref = weakref.ref(new)
        bodies = [b for b, _ in self._statics] + self.bodies
        shapes = [s for _, s in self._statics] + self.shapes
        for obj in bodies + shapes:
            object.__setattr__(obj, "_space", ref)
        new._bodies.update(dict.fromkeys(bodies))
        new._shapes.update(dict.fromkeys(shapes))
        old._bodies.clear()
        old._shapes.clear()
        old._bodies_to_check.clear()

    def _new_robot(self) -> tuple[pymunk.Body, pymunk.Shape]:
        """A robot: a dynamic body of mass 1 and infinite moment, and its circle."""
        body = pymunk.Body(1.0, float("inf"))
        shape = pymunk.Circle(body, self.config.robot.radius)
        _frictionless(shape)
        return body, shape

    # ------------------------------------------------------------------ stepping
    def step(self, moving: np.ndarray, new_headings: np.ndarray) -> Contacts:
        """Turn the robots ``moving`` (ascending indices) to ``new_headings`` and move them one step forward.

        Robots in the space that are not ``moving`` get zero velocity (they may still be pushed).
        """
        return self._move(moving, new_headings, False)

    def glide(self, moving: np.ndarray, new_headings: np.ndarray) -> Contacts:
        """The step of :meth:`step` when nothing can touch: move straight, without the solver.

        The caller guarantees it (every robot's clearance exceeds one step, every robot gap two
        steps), so pymunk would move each body by exactly ``step_length`` along its heading and find no
        contact; this writes that result into the bodies instead. Moved shapes are reindexed so that
        pymunk queries on :attr:`space` between steps see the robots where they are (a solver step
        refreshes the index itself; a glide would leave it one step behind).
        """
        return self._move(moving, new_headings, True)

    def _move(self, moving: np.ndarray, new_headings: np.ndarray, glide: bool) -> Contacts:
        moving = np.asarray(moving, np.int64)
        m = len(moving)
        out = _solver.SolverOut(np.empty(m, bool), np.empty(m, bool), np.empty(m, np.int8), np.zeros(1, bool),
                                np.zeros(len(self.bodies), bool))
        pairs, failed = _solver.physics(moving, np.asarray(new_headings, float), np.array([glide]),
                                        plain(self.addresses), (self.positions, self.headings, self.in_space),
                                        _solver.CHIPMUNK, _solver.scratch(), self._params, out)
        if failed:
            self.roll_back(np.flatnonzero(out.deep))
        return Contacts.from_pairs(pairs, len(self.bodies))

    def roll_back(self, deep: np.ndarray) -> None:
        """After settle sub-steps that left an overlap (robots ``deep`` in it): return the robots the solver
        could not push free (wedged in a narrowing gap) to their start, then read every pose.

        :attr:`positions` still hold the start of the step (the kernel leaves a failed world's poses
        unread). Every robot's start of step was free of walls and obstacles, so a rolled-back robot can
        only overlap robots that moved into its place; those are rolled back too, until no two robots
        overlap. No solver step follows (its stale push-out velocity would move the robots again).
        """
        start = self.positions
        back = {int(i) for i in deep}
        todo = sorted(back)
        pos = start.copy()
        live = np.flatnonzero(self.in_space)
        for i in live.tolist():
            pos[i] = tuple(self.bodies[i].position)
        two_r = 2 * self.config.robot.radius - SETTLE_TOLERANCE
        while todo:
            for i in todo:
                pos[i] = start[i]
            d = np.linalg.norm(pos[live][:, None, :] - pos[todo][None], axis=-1)  # (live, todo)
            hit = {int(live[k]) for k in np.flatnonzero((d < two_r).sum(axis=1) > np.isin(live, todo))}
            todo = sorted(hit - back)
            back |= hit
        for i in sorted(back):
            body = self.bodies[i]
            body.position = (float(start[i, 0]), float(start[i, 1]))
            body.velocity = (0.0, 0.0)
            self.space.reindex_shapes_for_body(body)
        self.positions[live] = pos[live]

    def remove(self, index: int) -> None:
        """Take robot ``index`` out of the space (it finished its period); its last pose is kept."""
        body, shape, space = self.bodies[index], self.shapes[index], self.space
        # pymunk's Space.remove(body, shape): its chipmunk calls and records (a world replaced on its map no
        # longer holds its bodies: nothing to remove there)
        if self.in_space[index] and _cp.cpSpaceContainsBody(space._space, body._body):
            _cp.cpSpaceRemoveBody(space._space, body._body)
            _cp.cpSpaceRemoveShape(space._space, shape._shape)
            for obj, objects in ((body, space._bodies), (shape, space._shapes)):
                object.__setattr__(obj, "_space", None)
                del objects[obj]
            self.in_space[index] = False

    def teleport(self, index: int, position: np.ndarray) -> None:
        """Move robot ``index`` to ``position`` (lifelong goals and tests); updates the array too."""
        self.bodies[index].position = (float(position[0]), float(position[1]))
        self.positions[index] = position
        self.space.reindex_shapes_for_body(self.bodies[index])
