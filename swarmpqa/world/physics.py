"""The pymunk world: walls, static obstacles and robot bodies, stepped in physics sub-steps.

A new :class:`PhysicsWorld` (and so a new ``pymunk.Space``) is built on every env reset, so nothing
leaks across episodes. The pymunk batch buffers are the exception: pymunk never frees the C arrays of
a ``pymunk.batch.Buffer``, so a buffer made per world leaked about 150 bytes per reset each (plus the
arrays it had grown); they are made once per thread (:data:`_BUFFERS`) and reused by every world, with
the batch calls' descriptors built once beside them (pymunk's wrappers build one per call).

Contacts are collected into a per-step :class:`Contacts` record, never stored on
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

import threading
from dataclasses import dataclass, field

import numpy as np
import pymunk
import pymunk.batch as pbatch
from pymunk._chipmunk import ffi, lib

from swarmpqa import _step_kernels
from swarmpqa.codes import OBSTACLE, PARTNER_NAMES, ROBOT, WALL
from swarmpqa.config import SwarmConfig
from swarmpqa.world.geometry import Obstacle

_F = pbatch.BodyFields
_READ = _F.BODY_ID | _F.POSITION
_WRITE = _F.ANGLE | _F.VELOCITY
_W_LAYOUT = pbatch.get_body_layout(_WRITE)
_AF = pbatch.ArbiterFields
_A_FIELDS = _AF.BODY_A_ID | _AF.BODY_B_ID | _AF.CONTACT_COUNT | _AF.DISTANCE_1 | _AF.DISTANCE_2
_A_LAYOUT = pbatch.get_arbiter_layout(_A_FIELDS)
_A_INT_STRIDE, _A_FLOAT_STRIDE = _A_LAYOUT.int_stride, _A_LAYOUT.float_stride
_SET_BODIES = ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched")
_GET_BODIES = ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched")
_GET_ARBITERS = ffi.addressof(lib, "pmSpaceArbiterIteratorFuncBatched")
SETTLE_TOLERANCE = 0.05  # largest overlap (world units) a settled step may leave
MAX_SETTLE = 12  # settle sub-steps at most per control step
_W_ANGLE, _W_VEL, _W_STRIDE = _W_LAYOUT[_F.ANGLE][0], _W_LAYOUT[_F.VELOCITY][0], _W_LAYOUT.float_stride
_POSE = _F.ANGLE | _F.POSITION
_P_LAYOUT = pbatch.get_body_layout(_POSE)
_P_ANGLE, _P_POS, _P_STRIDE = _P_LAYOUT[_F.ANGLE][0], _P_LAYOUT[_F.POSITION][0], _P_LAYOUT.float_stride


def _batch_data(fields, buf: pbatch.Buffer):
    """The descriptor that pymunk's batch calls build on every call, built once (same C iterators)."""
    data = ffi.new("pmBatchedData *")
    data.fields = fields.value
    data.floatArray = buf._float_arr
    data.intArray = buf._int_arr
    return data


class _Buffers(threading.local):
    """The batch buffers of this thread: ``read`` (body ids, positions) and ``arbiters`` grow as needed;
    ``write`` points at the writing world's own numpy records just before each write (never read into:
    pymunk would try to grow the numpy memory). Each has the descriptors of the calls made on it."""

    def __init__(self) -> None:
        self.read = pbatch.Buffer()
        self.arbiters = pbatch.Buffer()
        self.write = pbatch.Buffer()
        self.read_pos = _batch_data(_READ, self.read)
        self.read_arbiters = _batch_data(_A_FIELDS, self.arbiters)
        self.write_velocity = _batch_data(_WRITE, self.write)
        self.write_pose = _batch_data(_POSE, self.write)


_BUFFERS = _Buffers()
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
        self._step_length = float(config.robot.step_length)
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
            _frictionless(seg)
            space.add(body, seg)
            self._owner[body.id] = (WALL, i)
        for j, ob in enumerate(self.obstacles):
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
            if ob.vertices is None:
                shape = pymunk.Circle(body, ob.radius, ob.center)
            else:
                shape = pymunk.Poly(body, ob.vertices, radius=0.0)
            _frictionless(shape)
            space.add(body, shape)
            self._owner[body.id] = (OBSTACLE, j)
        self.bodies: list[pymunk.Body] = []
        r = config.robot.radius
        for i, (p, a) in enumerate(zip(positions, headings)):
            body = pymunk.Body(1.0, float("inf"))
            body.position = (float(p[0]), float(p[1]))
            body.angle = float(a)
            shape = pymunk.Circle(body, r)
            _frictionless(shape)
            space.add(body, shape)
            self._owner[body.id] = (ROBOT, i)
            self.bodies.append(body)
        self.in_space = np.ones(len(self.bodies), bool)
        self._body_ptrs = [b._body for b in self.bodies]
        self._id_to_index = {b.id: i for i, b in enumerate(self.bodies)}
        self._deep: list[int] = []  # robots in an overlap deeper than SETTLE_TOLERANCE at the last read
        self._pending: set[tuple[int, int]] = set()
        self._order = self._space_order()
        self._order_stale = False
        self.positions = np.array(positions, dtype=float).reshape(-1, 2)
        self.headings = np.array(headings, dtype=float).reshape(-1)

    # ------------------------------------------------------------------ contacts
    def _collect(self, last: int | None = None) -> float:
        """Keep the body-id pairs of the contacts in the arbiter buffer (one batch read, no callbacks).

        Without ``last`` the buffer is refilled from the space now. Returns the deepest overlap among the
        records from ``last`` on (the last sub-step's; 0 when nothing overlaps). A step has a handful of
        contacts at most, so plain Python on the decoded lists beats numpy's per-call overhead here.
        """
        buf = _BUFFERS.arbiters
        if last is None:
            buf.clear()
            lib.cpSpaceEachCachedArbiter(self.space._space, _GET_ARBITERS, _BUFFERS.read_arbiters)
            last = 0
        self._deep = []
        if not buf._int_arr.num:
            return 0.0
        ints = memoryview(buf.int_buf()).cast("P").tolist()
        floats = memoryview(buf.float_buf()).cast("d").tolist()
        pending = self._pending
        deepest = 0.0
        si, sf = _A_INT_STRIDE, _A_FLOAT_STRIDE
        for r in range(len(ints) // si):
            a, b = ints[r * si], ints[r * si + 1]
            pending.add((a, b))
            if r < last:
                continue
            d = floats[r * sf] if ints[r * si + 2] < 2 else min(floats[r * sf], floats[r * sf + 1])
            deepest = min(deepest, d)
            if d < -SETTLE_TOLERANCE:  # robots in this overlap (static partners are not robots)
                self._deep += [self._owner[x][1] for x in (a, b) if self._owner[x][0] == ROBOT]
        return -deepest

    def _contacts_of_step(self) -> Contacts:
        """Map the collected body-id pairs to (robot, partner kind, partner id), deduplicated."""
        contacts = Contacts()
        owner = self._owner
        for a, b in self._pending:
            ka, ia = owner[a]
            kb, ib = owner[b]
            if ka == ROBOT:
                contacts.add(ia, kb, ib)
            if kb == ROBOT:
                contacts.add(ib, ka, ia)
        self._pending = set()
        return contacts

    # ------------------------------------------------------------------ stepping
    def _space_order(self) -> np.ndarray:
        """Robot index of each body in the space's internal order (used by the batch API).

        The batch API also lists the static body (index -1 here); it is written with its own
        zero angle and velocity and its position is ignored.
        """
        buf = _BUFFERS.read
        buf.clear()
        pbatch.get_space_bodies(self.space, _F.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).copy()
        order = np.array([self._id_to_index.get(int(i), -1) for i in ids], dtype=np.int64)
        self._robot_rows = np.flatnonzero(order >= 0)
        self._row_robot = order[self._robot_rows]
        self._robot_row = np.full(len(self.bodies), -1, np.int64)  # record row of each robot in the space
        self._robot_row[self._row_robot] = self._robot_rows
        # one record per body (static ones keep zero angle and velocity); the buffer shares its memory
        self._rec = np.zeros((len(order), _W_STRIDE))
        self._pose = np.zeros((len(order), _P_STRIDE))  # static bodies stay at the origin, angle 0
        # their C views, made once (what pymunk's Buffer.set_float_buf makes on every call)
        self._rec_c = ffi.from_buffer("cpFloat[]", self._rec.reshape(-1))
        self._pose_c = ffi.from_buffer("cpFloat[]", self._pose.reshape(-1))
        return order

    def _write(self, angles: np.ndarray, vel: np.ndarray) -> None:
        """Set angle and velocity of every body in the space (rows in robot-index order)."""
        rec, rows, robots = self._rec, self._robot_rows, self._row_robot
        rec[rows, _W_ANGLE] = angles[robots]
        rec[rows, _W_VEL] = vel[robots, 0]
        rec[rows, _W_VEL + 1] = vel[robots, 1]
        self._set_bodies(_BUFFERS.write_velocity, self._rec_c)

    def _set_bodies(self, data, records) -> None:
        """Write ``records`` (the C view of ``_rec`` or ``_pose``: one row per body in space order) through
        this thread's write buffer: ``pbatch.set_space_bodies`` with the descriptor ``data`` (its fields)
        built once, and ``Buffer.set_float_buf`` done by hand on the view made once."""
        buf = _BUFFERS.write
        buf._float_buf = records  # = buf.set_float_buf(array), then the iterator reads from 0
        arr = buf._float_arr
        arr.arr = records
        arr.max = n = len(records)
        arr.num = 0
        lib.cpSpaceEachBody(self.space._space, _SET_BODIES, data)
        arr.num = n

    def _space_step(self, dt: float) -> None:
        """``space.step(dt)``; straight into chipmunk when the wrapper has nothing of its own to do
        (no body to check, no shape removed since the last step: nothing is added or removed mid-step)."""
        space = self.space
        if space._bodies_to_check or space._removed_shapes:
            space.step(dt)
        else:
            lib.cpSpaceStep(space._space, dt)

    def glide(self, moving: np.ndarray, new_headings: np.ndarray) -> Contacts:
        """The step of :meth:`step` when nothing can touch: move straight, without the solver.

        The caller guarantees it (every robot's clearance exceeds one step, every robot gap two
        steps), so pymunk would move each body by exactly ``step_length`` along its heading and find no
        contact; this writes that result into the bodies in one batch call instead. Moved shapes are
        reindexed so that pymunk queries on :attr:`space` between steps see the robots where they are
        (a solver step refreshes the index itself; a glide would leave it one step behind).
        """
        if self._order_stale:
            self._order, self._order_stale = self._space_order(), False
        moving = np.asarray(moving, np.int64)
        _step_kernels.glide_poses(moving, new_headings, self._step_length, self.positions, self.headings, self._pose,
                                  self._robot_rows, self._row_robot, _P_ANGLE, _P_POS)  # = glide_positions, sync
        self._set_bodies(_BUFFERS.write_pose, self._pose_c)
        ptr, bodies, reindex = self.space._space, self._body_ptrs, lib.cpSpaceReindexShapesForBody
        for i in moving.tolist():
            reindex(ptr, bodies[i])
        return Contacts()

    @staticmethod
    def glide_positions(config: SwarmConfig, positions: np.ndarray, headings: np.ndarray, moving: np.ndarray,
                        new_headings: np.ndarray) -> None:
        """The arithmetic of :meth:`glide` on pose arrays (rows ``moving``), for one world or many at once."""
        _step_kernels.glide(np.asarray(moving, np.int64), new_headings, float(config.robot.step_length), positions,
                            headings)

    def sync_poses(self, moving: np.ndarray) -> None:
        """Write the pose arrays into the bodies (one batch call) and reindex the ``moving`` ones."""
        if self._order_stale:
            self._order, self._order_stale = self._space_order(), False
        _step_kernels.pose_records(self._pose, self._robot_rows, self._row_robot, self.headings, self.positions,
                                   _P_ANGLE, _P_POS)
        self._set_bodies(_BUFFERS.write_pose, self._pose_c)
        ptr, bodies, reindex = self.space._space, self._body_ptrs, lib.cpSpaceReindexShapesForBody
        for i in np.asarray(moving).tolist():  # = space.reindex_shapes_for_body(self.bodies[i])
            reindex(ptr, bodies[i])

    def step(self, moving: np.ndarray, new_headings: np.ndarray) -> Contacts:
        """Turn the robots ``moving`` (indices) to ``new_headings`` and move them one step forward.

        Robots in the space that are not ``moving`` get zero velocity (they may still be pushed).
        """
        self._pending = set()
        if self._order_stale:
            self._order, self._order_stale = self._space_order(), False
        cfg = self.config.robot
        start = self.positions  # unchanged until the final read below (the roll-back's start of step)
        _step_kernels.solver_records(np.asarray(moving, np.int64), new_headings, float(cfg.step_length),
                                     self.headings, self._rec, self._robot_rows, self._row_robot, self._robot_row,
                                     _W_ANGLE, _W_VEL)
        self._set_bodies(_BUFFERS.write_velocity, self._rec_c)
        dt = 1.0 / cfg.n_substeps
        buf, ptr, arbiters = _BUFFERS.arbiters, self.space._space, _BUFFERS.read_arbiters
        buf.clear()
        for _ in range(cfg.n_substeps):  # every sub-step's contacts are appended to one buffer
            self._space_step(dt)
            last = buf._int_arr.num
            lib.cpSpaceEachCachedArbiter(ptr, _GET_ARBITERS, arbiters)
        depth = self._collect(last // _A_INT_STRIDE)
        if depth > SETTLE_TOLERANCE:  # positions are where the last overlap was measured
            zero = np.zeros_like(self.positions)
            for _ in range(MAX_SETTLE):  # settle: resolve residual overlap with zero commanded velocity
                self._write(self.headings, zero)
                self._space_step(dt)
                if self._collect() <= SETTLE_TOLERANCE:
                    break
            else:
                self._roll_back(start)
        buf = _BUFFERS.read
        buf.clear()
        lib.cpSpaceEachBody(self.space._space, _GET_BODIES, _BUFFERS.read_pos)  # = pbatch.get_space_bodies(.., _READ)
        xy = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 2)
        self.positions[self._row_robot] = xy[self._robot_rows]
        return self._contacts_of_step()

    def _roll_back(self, start: np.ndarray) -> None:
        """Return robots the solver could not push free (wedged in a narrowing gap) to their start.

        Every robot's start of step was free of walls and obstacles, so a rolled-back robot can only
        overlap robots that moved into its place; those are rolled back too, until no two robots
        overlap. No solver step follows (its stale push-out velocity would move the robots again).
        """
        back = set(self._deep)
        todo = list(back)
        pos = self._current_positions()
        two_r = 2 * self.config.robot.radius - SETTLE_TOLERANCE
        live = np.flatnonzero(self.in_space)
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

    def _current_positions(self) -> np.ndarray:
        buf = _BUFFERS.read
        buf.clear()
        pbatch.get_space_bodies(self.space, _READ, buf)
        xy = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 2)
        pos = self.positions.copy()
        pos[self._row_robot] = xy[self._robot_rows]
        return pos

    def remove(self, index: int) -> None:
        """Take robot ``index`` out of the space (it finished its period); its last pose is kept."""
        if self.in_space[index]:
            body = self.bodies[index]
            self.space.remove(body, *body.shapes)
            self.in_space[index] = False
            self._order_stale = True  # rebuilt once, at the next step, however many robots leave now

    def teleport(self, index: int, position: np.ndarray) -> None:
        """Move robot ``index`` to ``position`` (lifelong goals and tests); updates the array too."""
        self.bodies[index].position = (float(position[0]), float(position[1]))
        self.positions[index] = position
        self.space.reindex_shapes_for_body(self.bodies[index])
