"""The pymunk world: walls, static obstacles and robot bodies, stepped in physics sub-steps.

A new :class:`PhysicsWorld` (and so a new ``pymunk.Space``) is built on every env reset, so nothing
leaks across episodes. Contacts are collected into a per-step :class:`Contacts` record, never stored on
shapes: the space's contact list is read in one batch call after every sub-step (no Python collision
callbacks); every wall and obstacle sits on its own static body, so the body ids name the partner.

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

from dataclasses import dataclass, field

import numpy as np
import pymunk
import pymunk.batch as pbatch

from swarmpqa.config import SwarmConfig
from swarmpqa.world.geometry import Obstacle

ROBOT, OBSTACLE, WALL = 1, 2, 3
PARTNER_NAMES = {ROBOT: "robot", OBSTACLE: "obstacle", WALL: "wall"}
_F = pbatch.BodyFields
_READ = _F.BODY_ID | _F.POSITION
_WRITE = _F.ANGLE | _F.VELOCITY
_W_LAYOUT = pbatch.get_body_layout(_WRITE)
_AF = pbatch.ArbiterFields
_A_FIELDS = _AF.BODY_A_ID | _AF.BODY_B_ID | _AF.CONTACT_COUNT | _AF.DISTANCE_1 | _AF.DISTANCE_2
_A_LAYOUT = pbatch.get_arbiter_layout(_A_FIELDS)
_A_INT_STRIDE, _A_FLOAT_STRIDE = _A_LAYOUT.int_stride, _A_LAYOUT.float_stride
SETTLE_TOLERANCE = 0.05  # largest overlap (world units) a settled step may leave
MAX_SETTLE = 12  # settle sub-steps at most per control step
_W_ANGLE, _W_VEL, _W_STRIDE = _W_LAYOUT[_F.ANGLE][0], _W_LAYOUT[_F.VELOCITY][0], _W_LAYOUT.float_stride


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
        space.collision_persistence = 1  # the arbiter list then holds only this step's contacts
        self.space = space
        # every wall and obstacle sits on its own static body, so a contact's body ids name its partner
        self._owner: dict[int, tuple[int, int]] = {}
        t = 10.0
        for i, (a, b) in enumerate([((-t, -t), (w + t, -t)), ((w + t, -t), (w + t, h + t)),
                                    ((w + t, h + t), (-t, h + t)), ((-t, h + t), (-t, -t))]):
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
            seg = pymunk.Segment(body, a, b, t)
            seg.friction = 0.0
            space.add(body, seg)
            self._owner[body.id] = (WALL, i)
        for j, ob in enumerate(self.obstacles):
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
            if ob.vertices is None:
                shape = pymunk.Circle(body, ob.radius, ob.center)
            else:
                shape = pymunk.Poly(body, ob.vertices, radius=0.0)
            shape.friction = 0.0
            space.add(body, shape)
            self._owner[body.id] = (OBSTACLE, j)
        self.bodies: list[pymunk.Body] = []
        r = config.robot.radius
        for i, (p, a) in enumerate(zip(positions, headings)):
            body = pymunk.Body(1.0, float("inf"))
            body.position = (float(p[0]), float(p[1]))
            body.angle = float(a)
            shape = pymunk.Circle(body, r)
            shape.friction = 0.0
            shape.elasticity = 0.0
            space.add(body, shape)
            self._owner[body.id] = (ROBOT, i)
            self.bodies.append(body)
        self.in_space = np.ones(len(self.bodies), bool)
        self._id_to_index = {b.id: i for i, b in enumerate(self.bodies)}
        self._abuf = pbatch.Buffer()
        self._pending: list[np.ndarray] = []
        ids = np.array(sorted(self._owner), dtype=np.uintp)
        self._sorted_ids = ids
        self._owner_kind = np.array([self._owner[int(i)][0] for i in ids], dtype=np.int64)
        self._owner_ident = np.array([self._owner[int(i)][1] for i in ids], dtype=np.int64)
        self._buf = pbatch.Buffer()
        self._order = self._space_order()
        self.positions = np.array(positions, dtype=float).reshape(-1, 2)
        self.headings = np.array(headings, dtype=float).reshape(-1)

    # ------------------------------------------------------------------ contacts
    def _collect(self) -> float:
        """Keep the body-id pairs of the contacts the space holds now (one batch read, no callbacks).

        Returns the deepest overlap among them (0 when nothing overlaps).
        """
        buf = self._abuf
        buf.clear()
        pbatch.get_space_arbiters(self.space, _A_FIELDS, buf)
        ints = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        if not len(ints):
            return 0.0
        ints = ints.reshape(-1, _A_INT_STRIDE)
        self._pending.append(ints[:, :2].copy())
        dist = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, _A_FLOAT_STRIDE)
        count = ints[:, 2]
        deepest = np.where(count >= 2, np.minimum(dist[:, 0], dist[:, 1]), dist[:, 0])
        return float(max(-deepest.min(), 0.0))

    def _contacts_of_step(self) -> Contacts:
        """Map the collected body ids to (robot, partner kind, partner id), deduplicated."""
        contacts = Contacts()
        if not self._pending:
            return contacts
        pos = np.searchsorted(self._sorted_ids, np.concatenate(self._pending)).reshape(-1, 2)
        self._pending = []
        n = len(self._sorted_ids)
        code = np.unique(pos[:, 0] * n + pos[:, 1])
        pos = np.stack([code // n, code % n], axis=1)
        kind, ident = self._owner_kind[pos], self._owner_ident[pos]  # (p, 2)
        for (ka, kb), (ia, ib) in zip(kind.tolist(), ident.tolist()):
            if ka == ROBOT:
                contacts.add(ia, kb, ib)
            if kb == ROBOT:
                contacts.add(ib, ka, ia)
        return contacts

    # ------------------------------------------------------------------ stepping
    def _space_order(self) -> np.ndarray:
        """Robot index of each body in the space's internal order (used by the batch API).

        The batch API also lists the static body (index -1 here); it is written with its own
        zero angle and velocity and its position is ignored.
        """
        self._buf.clear()
        pbatch.get_space_bodies(self.space, _F.BODY_ID, self._buf)
        ids = np.frombuffer(self._buf.int_buf(), dtype=np.uintp)
        order = np.array([self._id_to_index.get(int(i), -1) for i in ids], dtype=np.int64)
        self._robot_rows = np.flatnonzero(order >= 0)
        return order

    def _write(self, angles: np.ndarray, vel: np.ndarray) -> None:
        """Set angle and velocity of every body in the space (rows in robot-index order)."""
        order, rows = self._order, self._robot_rows
        rec = np.zeros((len(order), _W_STRIDE))
        rec[rows, _W_ANGLE] = angles[order[rows]]
        rec[rows, _W_VEL:_W_VEL + 2] = vel[order[rows]]
        self._buf.clear()
        self._buf.set_float_buf(rec.tobytes())
        pbatch.set_space_bodies(self.space, _WRITE, self._buf)

    def step(self, moving: np.ndarray, new_headings: np.ndarray) -> Contacts:
        """Turn the robots ``moving`` (indices) to ``new_headings`` and move them one step forward.

        Robots in the space that are not ``moving`` get zero velocity (they may still be pushed).
        """
        self._pending = []
        cfg = self.config.robot
        self.headings[moving] = new_headings
        vel = np.zeros_like(self.positions)
        vel[moving, 0] = cfg.step_length * np.cos(new_headings)
        vel[moving, 1] = cfg.step_length * np.sin(new_headings)
        self._write(self.headings, vel)
        dt = 1.0 / cfg.n_substeps
        for _ in range(cfg.n_substeps):
            self.space.step(dt)
            self._collect()
        zero = np.zeros_like(vel)
        for _ in range(MAX_SETTLE):  # settle: resolve residual overlap with zero commanded velocity
            self._write(self.headings, zero)
            self.space.step(dt)
            if self._collect() <= SETTLE_TOLERANCE:
                break
        self._buf.clear()
        pbatch.get_space_bodies(self.space, _READ, self._buf)
        xy = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(-1, 2)
        self.positions[self._order[self._robot_rows]] = xy[self._robot_rows]
        return self._contacts_of_step()

    def remove(self, index: int) -> None:
        """Take robot ``index`` out of the space (it finished its period); its last pose is kept."""
        if self.in_space[index]:
            body = self.bodies[index]
            self.space.remove(body, *body.shapes)
            self.in_space[index] = False
            self._order = self._space_order()

    def teleport(self, index: int, position: np.ndarray) -> None:
        """Move robot ``index`` to ``position`` (lifelong goals and tests); updates the array too."""
        self.bodies[index].position = (float(position[0]), float(position[1]))
        self.positions[index] = position
        self.space.reindex_shapes_for_body(self.bodies[index])
