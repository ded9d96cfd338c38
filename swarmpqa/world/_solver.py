"""One control step of the pymunk worlds of a batch, in one compiled call.

:func:`physics` moves the robots of every world that steps: a world in which nothing can touch glides
(straight moves written into its bodies), every other one takes the solver step of
:class:`swarmpqa.world.physics.PhysicsWorld` -- velocities, ``n_substeps`` chipmunk steps with the
contacts of each read off the space's cached arbiters, the settle sub-steps while an overlap is deeper
than the tolerance, the positions read back -- and the contacts of the step come out as sorted
``(slot, partner kind, partner id)`` rows, with each acting robot's hit flags.

The kernel calls chipmunk inside pymunk's own compiled library, by the C addresses of its functions
(:data:`CHIPMUNK`), handed in as plain integers and called through the typed pointer casts of
:func:`_call_pd`, :func:`_call_pp` and :func:`_call_ppp`: since the addresses are arguments, not globals,
the compiled code is cached on disk and the addresses are read at run time (ctypes function pointers as
arguments would do the same, but numba's dispatcher takes ~12 us a call to type them). Every function
called takes pointers and doubles only (no struct by value, so the calls follow
every platform's C convention): bodies are written and read one at a time through pymunk's batch
iterators, whose buffers live in :class:`Scratch`. The worlds' pymunk objects are kept alive by their
:class:`~swarmpqa.world.physics.PhysicsWorld`; the kernel only sees their addresses (:class:`Bodies`).
"""

from __future__ import annotations

import math
import threading
from typing import NamedTuple

import numpy as np
import pymunk.batch as pbatch
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic
from pymunk._chipmunk import ffi, lib

from swarmpqa.codes import OBSTACLE, ROBOT, WALL


def address(pointer) -> int:
    """The C address of a cffi pointer, as a Python int."""
    return int(ffi.cast("uintptr_t", pointer))


def _function(name: str) -> int:
    return address(ffi.addressof(lib, name))


class Chipmunk(NamedTuple):
    """The C addresses of the functions :func:`physics` calls (pymunk's compiled chipmunk), all ``void``."""

    space_step: int  # cpSpaceStep(space, dt)
    each_arbiter: int  # cpSpaceEachCachedArbiter(space, iterator, data)
    reindex: int  # cpSpaceReindexShapesForBody(space, body): the spatial index follows a moved body
    set_body: int  # pmSpaceBodySetIteratorFuncBatched(body, data): pop the body's fields off data's floats
    get_body: int  # pmSpaceBodyGetIteratorFuncBatched(body, data): push them onto data's floats
    arbiter_iterator: int  # pmSpaceArbiterIteratorFuncBatched (each_arbiter's iterator)


CHIPMUNK = Chipmunk(
    space_step=_function("cpSpaceStep"), each_arbiter=_function("cpSpaceEachCachedArbiter"),
    reindex=_function("cpSpaceReindexShapesForBody"), set_body=_function("pmSpaceBodySetIteratorFuncBatched"),
    get_body=_function("pmSpaceBodyGetIteratorFuncBatched"),
    arbiter_iterator=_function("pmSpaceArbiterIteratorFuncBatched"))

_F, _AF = pbatch.BodyFields, pbatch.ArbiterFields
_VELOCITY_FIELDS = _F.ANGLE | _F.VELOCITY
_POSE_FIELDS = _F.ANGLE | _F.POSITION
ARBITER_FIELDS = _AF.BODY_A_ID | _AF.BODY_B_ID | _AF.CONTACT_COUNT | _AF.DISTANCE_1 | _AF.DISTANCE_2
_V_LAYOUT, _P_LAYOUT = pbatch.get_body_layout(_VELOCITY_FIELDS), pbatch.get_body_layout(_POSE_FIELDS)
_A_LAYOUT = pbatch.get_arbiter_layout(ARBITER_FIELDS)


class Bodies(NamedTuple):
    """The C addresses of a batch's pymunk objects, and the body ids that name a contact's partner."""

    space: np.ndarray  # (E,) int64 cpSpace* of each world
    body: np.ndarray  # (S,) int64 cpBody* of each slot's robot
    ident: np.ndarray  # (S,) uint64 the robot body's id (pymunk's Body.id)
    static_ident: np.ndarray  # (E, K) uint64 ids of each world's static bodies
    static_kind: np.ndarray  # (E, K) int64 their partner kind (WALL, OBSTACLE; 0: no body in this column)
    static_index: np.ndarray  # (E, K) int64 their partner id (wall 0-3, obstacle index)


class Poses(NamedTuple):
    """The robots' state arrays the step reads and writes in place (rows: slots)."""

    positions: np.ndarray  # (S, 2)
    headings: np.ndarray  # (S,)
    in_space: np.ndarray  # (S,) bool: the robot's body is in its world's space


class SolverParams(NamedTuple):
    """The constants of :func:`physics`."""

    n: int  # robots per world
    step_length: float  # distance per control step (the commanded speed over the unit time step)
    substeps: int  # solver sub-steps per control step (dt = 1 / substeps)
    tolerance: float  # largest overlap a settled step may leave
    max_settle: int  # settle sub-steps at most
    velocity_columns: tuple  # (angle, velocity) offsets in the record set_body pops with the velocity fields
    pose_columns: tuple  # (angle, position) offsets in the pose record
    strides: tuple  # (ints, floats) per arbiter record


class Scratch(NamedTuple):
    """Addresses of one thread's batch-iterator buffers (:func:`scratch`)."""

    head: int  # pmFloatArray whose arr is ``records``: set_body pops from it, get_body pushes onto it
    records: np.ndarray  # (8,) float64 one body's fields
    set_velocity: int  # pmBatchedData: angle and velocity from ``head``
    set_pose: int  # pmBatchedData: angle and position from ``head``
    get_position: int  # pmBatchedData: position onto ``head``
    arbiters: int  # pmBatchedData of the arbiter records (chipmunk grows its arrays)
    arbiter_ints: int  # its pmIntArray
    arbiter_floats: int  # its pmFloatArray


class SolverOut(NamedTuple):
    """What :func:`physics` writes besides the poses."""

    hit_static: np.ndarray  # (m,) bool: the row's robot touched a wall or an obstacle
    hit_robot: np.ndarray  # (m,) bool: it touched a robot
    partner: np.ndarray  # (m,) int8 kind of its first partner in (kind, id) order, 0 for none
    failed: np.ndarray  # (E,) bool: the settle sub-steps left an overlap (the caller rolls it back)
    deep: np.ndarray  # (S,) bool: robots in that overlap (rows of failed worlds)


class _Thread(threading.local):
    """The buffers of :class:`Scratch` for this thread, kept alive with it."""

    def __init__(self) -> None:
        self.records = np.zeros(8)
        self.floats = ffi.new("pmFloatArray *")
        self.floats.max = len(self.records)  # never reached: one body's fields at a time, from 0
        self.floats.arr = ffi.cast("double *", self.records.ctypes.data)
        self.ints_records = np.zeros(8, np.uint64)
        self.ints = ffi.new("pmIntArray *")
        self.ints.max = len(self.ints_records)
        self.ints.arr = ffi.cast("uintptr_t *", self.ints_records.ctypes.data)
        self.arbiter_buffer = pbatch.Buffer()
        self.data = [self._data(fields, self.ints, self.floats)
                     for fields in (_VELOCITY_FIELDS, _POSE_FIELDS, _F.POSITION)]
        buf = self.arbiter_buffer
        self.data.append(self._data(ARBITER_FIELDS, buf._int_arr, buf._float_arr))
        self.scratch = Scratch(address(self.floats), self.records, *(address(d) for d in self.data),
                               address(buf._int_arr), address(buf._float_arr))

    @staticmethod
    def _data(fields, ints, floats):
        data = ffi.new("pmBatchedData *")
        data.fields = fields.value
        data.intArray = ints
        data.floatArray = floats
        return data


_THREAD = _Thread()


def scratch() -> Scratch:
    """This thread's buffers (each thread that steps worlds gets its own)."""
    return _THREAD.scratch


def params(n: int, step_length: float, substeps: int, tolerance: float, max_settle: int) -> SolverParams:
    """The kernel's constants, with the record offsets of pymunk's batch layouts."""
    return SolverParams(n=n, step_length=float(step_length), substeps=int(substeps), tolerance=float(tolerance),
                        max_settle=int(max_settle),
                        velocity_columns=(_V_LAYOUT[_F.ANGLE][0], _V_LAYOUT[_F.VELOCITY][0]),
                        pose_columns=(_P_LAYOUT[_F.ANGLE][0], _P_LAYOUT[_F.POSITION][0]),
                        strides=(_A_LAYOUT.int_stride, _A_LAYOUT.float_stride))


@intrinsic
def _pointer(typingctx, addr):
    """The integer ``addr`` as a ``void *`` (for :func:`numba.carray`)."""
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.voidptr))
    return types.voidptr(addr), codegen


def _codegen(argtypes: str):
    """Code for ``f(fn, *args)``: call the C function at address ``fn`` (an integer) as ``void fn(args)``,
    argument ``k`` a pointer (``argtypes[k] == "p"``, from an integer) or a double (``"d"``)."""
    def codegen(context, builder, signature, values):
        ptr, dbl = ir.IntType(8).as_pointer(), ir.DoubleType()
        params = [ptr if t == "p" else dbl for t in argtypes]
        target = builder.inttoptr(values[0], ir.FunctionType(ir.VoidType(), params).as_pointer())
        builder.call(target, [builder.inttoptr(v, ptr) if t == "p" else v for t, v in zip(argtypes, values[1:])])
        return context.get_dummy_value()
    return codegen


@intrinsic
def _call_pd(typingctx, fn, a, x):
    """``fn(a, x)``: cpSpaceStep(space, dt)."""
    if isinstance(fn, types.Integer) and isinstance(a, types.Integer) and isinstance(x, types.Float):
        return types.none(fn, a, x), _codegen("pd")
    return None


@intrinsic
def _call_pp(typingctx, fn, a, b):
    """``fn(a, b)``: reindex(space, body), set_body / get_body(body, data)."""
    if all(isinstance(t, types.Integer) for t in (fn, a, b)):
        return types.none(fn, a, b), _codegen("pp")
    return None


@intrinsic
def _call_ppp(typingctx, fn, a, b, c):
    """``fn(a, b, c)``: each_arbiter(space, iterator, data)."""
    if all(isinstance(t, types.Integer) for t in (fn, a, b, c)):
        return types.none(fn, a, b, c), _codegen("ppp")
    return None


@njit(cache=True)
def _count(array_head):
    """The ``num`` field of a pymunk batch array (int at offset 0), as a writable view."""
    return carray(_pointer(array_head), 1, np.int32)


@njit(cache=True)
def _records(array_head):
    """The ``num`` records of a pymunk batch array as raw 8-byte words (its ``arr`` pointer at offset 8,
    read now: chipmunk may have moved it while growing the array)."""
    num = carray(_pointer(array_head), 1, np.int32)[0]
    arr = carray(_pointer(array_head), 2, np.int64)[1]
    return carray(_pointer(arr), num, np.uint64), carray(_pointer(arr), num, np.float64)


@njit(cache=True)
def _owner(x, w, n, bodies):
    """(kind, id) of the body whose id is ``x`` in world ``w`` (0, -1 when none is)."""
    space, body, ident, static_ident, static_kind, static_index = bodies
    for i in range(n):
        if ident[w * n + i] == x:
            return ROBOT, i
    for j in range(static_ident.shape[1]):
        if static_kind[w, j] != 0 and static_ident[w, j] == x:
            return static_kind[w, j], static_index[w, j]
    return 0, -1


@njit(cache=True)
def _set(fn, body, data, scratch, angle, x, y, columns):
    """Write one body's angle and vector field (velocity or position, at ``columns``) through ``data``."""
    head, records, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    records[columns[0]] = angle
    records[columns[1]] = x
    records[columns[1] + 1] = y
    _count(head)[0] = 0
    _call_pp(fn, body, data)


@njit(cache=True)
def _collect(w, first, bodies, scratch, params, pend, fill, deep):
    """Append the body-id pairs of the arbiter records to ``pend`` (filled up to ``fill``) and flag in
    ``deep`` the robots of overlaps deeper than the tolerance among the records from ``first`` on.
    Returns (array, fill, depth): depth is the deepest such overlap (0 when nothing overlaps)."""
    head, records, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    n, step_length, substeps, tolerance, max_settle, velocity_columns, pose_columns, strides = params
    si, sf = strides
    deep[:] = False
    ints = _records(arbiter_ints)[0]
    floats = _records(arbiter_floats)[1]
    deepest = 0.0
    for r in range(ints.shape[0] // si):
        a, b = ints[r * si], ints[r * si + 1]
        if fill == pend.shape[0]:
            grown = np.empty((2 * fill, 2), np.uint64)
            grown[:fill] = pend
            pend = grown
        pend[fill, 0], pend[fill, 1] = a, b
        fill += 1
        if r < first:
            continue
        d = floats[r * sf] if ints[r * si + 2] < 2 else min(floats[r * sf], floats[r * sf + 1])
        deepest = min(deepest, d)
        if d < -tolerance:
            for x in (a, b):
                kind, i = _owner(x, w, n, bodies)
                if kind == ROBOT:
                    deep[i] = True
    return pend, fill, -deepest


@njit(cache=True)
def _arbiters(space, chipmunk, scratch, keep):
    """Read the space's cached arbiters into the arbiter buffer, after its records (``keep``) or anew."""
    space_step, each_arbiter, reindex, set_body, get_body, arbiter_iterator = chipmunk
    head, records, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    if not keep:
        _count(arbiter_ints)[0] = 0
        _count(arbiter_floats)[0] = 0
    _call_ppp(each_arbiter, space, arbiter_iterator, arbiters)


@njit(cache=True)
def _glide(w, rows, slots, turned, bodies, poses, chipmunk, scratch, params):
    """World ``w``'s contact-free step: straight moves along the new headings, written into its bodies,
    whose shapes are then reindexed (pymunk queries between steps see the robots where they are)."""
    space, body, ident, static_ident, static_kind, static_index = bodies
    positions, headings, in_space = poses
    space_step, each_arbiter, reindex, set_body, get_body, arbiter_iterator = chipmunk
    head, records, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    n, step_length, substeps, tolerance, max_settle, velocity_columns, pose_columns, strides = params
    for k in range(rows[0], rows[1]):
        s = slots[k]
        headings[s] = turned[k]
        positions[s, 0] += step_length * math.cos(turned[k])
        positions[s, 1] += step_length * math.sin(turned[k])
    for s in range(w * n, (w + 1) * n):
        if in_space[s]:
            _set(set_body, body[s], set_pose, scratch, headings[s], positions[s, 0], positions[s, 1], pose_columns)
    for k in range(rows[0], rows[1]):
        _call_pp(reindex, space[w], body[slots[k]])


@njit(cache=True)
def _command(w, rows, slots, turned, bodies, poses, chipmunk, scratch, params, moving):
    """Turn the moving robots of world ``w`` and set every robot's velocity: ``step_length`` along the
    new heading for the moving ones (``moving``), zero for the rest (``moving`` False: the settle steps)."""
    space, body, ident, static_ident, static_kind, static_index = bodies
    positions, headings, in_space = poses
    space_step, each_arbiter, reindex, set_body, get_body, arbiter_iterator = chipmunk
    head, records, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    n, step_length, substeps, tolerance, max_settle, velocity_columns, pose_columns, strides = params
    velocity = np.zeros((n, 2))
    if moving:
        for k in range(rows[0], rows[1]):
            headings[slots[k]] = turned[k]
            velocity[slots[k] - w * n, 0] = step_length * math.cos(turned[k])
            velocity[slots[k] - w * n, 1] = step_length * math.sin(turned[k])
    for i in range(n):
        s = w * n + i
        if in_space[s]:
            _set(set_body, body[s], set_velocity, scratch, headings[s], velocity[i, 0], velocity[i, 1],
                 velocity_columns)


@njit(cache=True)
def _solve(w, rows, slots, turned, bodies, poses, chipmunk, scratch, params, pend, deep):
    """World ``w``'s solver step (see :meth:`swarmpqa.world.physics.PhysicsWorld.step`). Returns the
    pending pairs (``pend`` or its grown copy, and its fill) and whether the settle steps failed (then the
    poses are left unread)."""
    space, body, ident, static_ident, static_kind, static_index = bodies
    positions, headings, in_space = poses
    space_step, each_arbiter, reindex, set_body, get_body, arbiter_iterator = chipmunk
    head, records, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    n, step_length, substeps, tolerance, max_settle, velocity_columns, pose_columns, strides = params
    _command(w, rows, slots, turned, bodies, poses, chipmunk, scratch, params, True)
    dt = 1.0 / substeps
    _count(arbiter_ints)[0] = 0
    _count(arbiter_floats)[0] = 0
    last = 0
    for _ in range(substeps):  # every sub-step's contacts are appended to one buffer
        _call_pd(space_step, space[w], dt)
        last = _count(arbiter_ints)[0]
        _arbiters(space[w], chipmunk, scratch, True)
    pend, fill, depth = _collect(w, last // strides[0], bodies, scratch, params, pend, 0, deep)
    if depth > tolerance:  # settle: resolve residual overlap with zero commanded velocity
        settled = False
        for _ in range(max_settle):
            _command(w, rows, slots, turned, bodies, poses, chipmunk, scratch, params, False)
            _call_pd(space_step, space[w], dt)
            _arbiters(space[w], chipmunk, scratch, False)
            pend, fill, depth = _collect(w, 0, bodies, scratch, params, pend, fill, deep)
            if depth <= tolerance:
                settled = True
                break
        if not settled:
            return pend, fill, True
    for s in range(w * n, (w + 1) * n):
        if in_space[s]:
            _count(head)[0] = 0
            _call_pp(get_body, body[s], get_position)
            positions[s, 0] = records[0]
            positions[s, 1] = records[1]
    return pend, fill, False


_KIND, _SLOT = 1 << 24, 1 << 26  # a contact row's sort key: slot * _SLOT + kind * _KIND + partner id


@njit(cache=True)
def _keys(w, n, bodies, pend, fill, out, count):
    """The sort keys of the (robot slot, partner kind, partner id) rows of the first ``fill`` pairs of
    ``pend``, appended to ``out`` (filled up to ``count``; the array, maybe grown, and its fill returned)."""
    for p in range(fill):
        ka, ia = _owner(pend[p, 0], w, n, bodies)
        kb, ib = _owner(pend[p, 1], w, n, bodies)
        for kind, i, other, j in ((ka, ia, kb, ib), (kb, ib, ka, ia)):
            if kind == ROBOT:
                if count == out.shape[0]:
                    grown = np.empty(2 * count, np.int64)
                    grown[:count] = out
                    out = grown
                out[count] = (w * n + i) * _SLOT + other * _KIND + j
                count += 1
    return out, count


@njit(cache=True)
def physics(slots, turned, clear, bodies, poses, chipmunk, scratch, params, out):
    """Move the robots of ``slots`` (ascending; every live robot of the worlds that step) to the headings
    ``turned``: worlds flagged in ``clear`` glide, the others take the solver step. Writes the poses and
    ``out`` (:class:`SolverOut`: ``failed`` is cleared first, ``deep`` written for failed worlds only);
    returns the step's contacts, (k, 3) int64 rows (slot, partner kind, partner id), sorted and unique,
    and the number of failed worlds."""
    hit_static, hit_robot, partner, failed, deep = out
    n, step_length, substeps, tolerance, max_settle, velocity_columns, pose_columns, strides = params
    m = slots.shape[0]
    failed[:] = False
    n_failed = 0
    pend = np.empty((64, 2), np.uint64)
    keys, count = np.empty(64, np.int64), 0
    here = np.zeros(n, np.bool_)
    a = 0
    while a < m:
        w = slots[a] // n
        b = a
        while b < m and slots[b] // n == w:
            b += 1
        if clear[w]:
            _glide(w, (a, b), slots, turned, bodies, poses, chipmunk, scratch, params)
        else:
            pend, fill, stuck = _solve(w, (a, b), slots, turned, bodies, poses, chipmunk, scratch, params,
                                       pend, here)
            if stuck:
                failed[w] = True
                n_failed += 1
                deep[w * n:(w + 1) * n] = here
            keys, count = _keys(w, n, bodies, pend, fill, keys, count)
        a = b
    unique = np.unique(keys[:count])
    pairs = np.empty((unique.shape[0], 3), np.int64)
    hit_static[:] = False
    hit_robot[:] = False
    partner[:] = 0
    for r in range(unique.shape[0]):
        key = unique[r]
        slot, kind, ident = key // _SLOT, (key % _SLOT) // _KIND, key % _KIND
        pairs[r, 0], pairs[r, 1], pairs[r, 2] = slot, kind, ident
        k = np.searchsorted(slots, slot)
        if k < m and slots[k] == slot:  # a robot that acted (one pushed while out of its period cannot be)
            if partner[k] == 0:  # the first row of a slot has its smallest kind
                partner[k] = kind
            hit_static[k] = hit_static[k] or kind == WALL or kind == OBSTACLE
            hit_robot[k] = hit_robot[k] or kind == ROBOT
    return pairs, n_failed
