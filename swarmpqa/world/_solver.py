"""One control step of the pymunk worlds of a batch, in one compiled call.

:func:`physics` moves the robots of every world that steps: a world in which nothing can touch glides
(straight moves written into its bodies), every other one takes the solver step of
:class:`swarmpqa.world.physics.PhysicsWorld` -- velocities, ``n_substeps`` chipmunk steps with the
contacts of each read off the space's cached arbiters, the settle sub-steps while an overlap is deeper
than the tolerance, the positions read back -- and the contacts of the step come out as sorted
``(slot, partner kind, partner id)`` rows, with each acting robot's hit flags.

The kernel calls chipmunk inside pymunk's own compiled library by the C addresses of its functions,
through :mod:`swarmpqa.world._chipmunk` (:data:`CHIPMUNK`, the per-thread buffers :class:`Scratch`). The
worlds' pymunk objects are kept alive by their :class:`~swarmpqa.world.physics.PhysicsWorld`; the kernel
only sees their addresses (:class:`Bodies`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from swarmpqa.codes import OBSTACLE, ROBOT, WALL
from swarmpqa.world import _chipmunk as cm
from swarmpqa.world._chipmunk import ARBITER_FIELDS, CHIPMUNK, MEMBERSHIP, Chipmunk, Scratch, address, scratch

__all__ = ["ARBITER_FIELDS", "CHIPMUNK", "MEMBERSHIP", "Bodies", "Chipmunk", "Handover", "Poses", "Scratch",
           "SolverOut", "SolverParams", "address", "params", "physics", "scratch", "take_over"]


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


class SolverOut(NamedTuple):
    """What :func:`physics` writes besides the poses."""

    hit_static: np.ndarray  # (m,) bool: the row's robot touched a wall or an obstacle
    hit_robot: np.ndarray  # (m,) bool: it touched a robot
    partner: np.ndarray  # (m,) int8 kind of its first partner in (kind, id) order, 0 for none
    failed: np.ndarray  # (E,) bool: the settle sub-steps left an overlap (the caller rolls it back)
    deep: np.ndarray  # (S,) bool: robots in that overlap (rows of failed worlds)


def params(n: int, step_length: float, substeps: int, tolerance: float, max_settle: int) -> SolverParams:
    """The kernel's constants, with the record offsets of pymunk's batch layouts."""
    return SolverParams(n=n, step_length=float(step_length), substeps=int(substeps), tolerance=float(tolerance),
                        max_settle=int(max_settle),
                        velocity_columns=(cm.V_LAYOUT[cm.F.ANGLE][0], cm.V_LAYOUT[cm.F.VELOCITY][0]),
                        pose_columns=(cm.P_LAYOUT[cm.F.ANGLE][0], cm.P_LAYOUT[cm.F.POSITION][0]),
                        strides=(cm.A_LAYOUT.int_stride, cm.A_LAYOUT.float_stride))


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
    cm.count(head)[0] = 0
    cm.call_pp(fn, body, data)


class Handover(NamedTuple):
    """The C addresses of a world's pymunk objects that a kept-map reset moves into a new space
    (:func:`take_over`)."""

    static_body: np.ndarray  # (K,) int64 cpBody* of the walls and obstacles, in the order a new build adds them
    static_shape: np.ndarray  # (K,) int64 their cpShape*
    body: np.ndarray  # (n,) int64 the robots' cpBody*
    shape: np.ndarray  # (n,) int64 their cpShape*


@njit(cache=True)
def take_over(old, new, handover, was_in, positions, headings, membership, set_body, scratch, params):
    """Move a world's objects (``handover``, a :class:`Handover`) from space ``old`` into space ``new`` with the
    chipmunk calls a new build makes, in its order: the statics out, their bodies in, then their shapes
    (chipmunk numbers shapes by the order a space receives them), then each robot out (where ``was_in``),
    reset and posed at ``positions`` / ``headings``, and in. A robot's reset: a zero-length position update
    clears the solver's bias velocities (chipmunk applies a step's overlap correction at the next step's
    position update), then zero velocity, then the pose. ``membership`` is
    :data:`~swarmpqa.world._chipmunk.MEMBERSHIP`, ``params`` a :class:`SolverParams` (its record offsets)."""
    static_body, static_shape, body, shape = handover
    remove_body, remove_shape, add_body, add_shape, update_position = membership
    head, records, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    n, step_length, substeps, tolerance, max_settle, velocity_columns, pose_columns, strides = params
    for k in range(static_body.shape[0]):
        cm.call_pp(remove_body, old, static_body[k])
        cm.call_pp(remove_shape, old, static_shape[k])
    for k in range(static_body.shape[0]):
        cm.call_pp(add_body, new, static_body[k])
    for k in range(static_shape.shape[0]):
        cm.call_pp(add_shape, new, static_shape[k])
    for i in range(body.shape[0]):
        if was_in[i]:
            cm.call_pp(remove_body, old, body[i])
            cm.call_pp(remove_shape, old, shape[i])
        cm.call_pd(update_position, body[i], 0.0)
        _set(set_body, body[i], set_velocity, scratch, headings[i], 0.0, 0.0, velocity_columns)
        _set(set_body, body[i], set_pose, scratch, headings[i], positions[i, 0], positions[i, 1], pose_columns)
        cm.call_pp(add_body, new, body[i])
        cm.call_pp(add_shape, new, shape[i])


@njit(cache=True)
def _collect(w, first, bodies, scratch, params, pend, fill, deep):
    """Append the body-id pairs of the arbiter records to ``pend`` (filled up to ``fill``) and flag in
    ``deep`` the robots of overlaps deeper than the tolerance among the records from ``first`` on.
    Returns (array, fill, depth): depth is the deepest such overlap (0 when nothing overlaps)."""
    head, records, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    n, step_length, substeps, tolerance, max_settle, velocity_columns, pose_columns, strides = params
    si, sf = strides
    deep[:] = False
    ints = cm.records(arbiter_ints)[0]
    floats = cm.records(arbiter_floats)[1]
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
        cm.count(arbiter_ints)[0] = 0
        cm.count(arbiter_floats)[0] = 0
    cm.call_ppp(each_arbiter, space, arbiter_iterator, arbiters)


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
        cm.call_pp(reindex, space[w], body[slots[k]])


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
    cm.count(arbiter_ints)[0] = 0
    cm.count(arbiter_floats)[0] = 0
    last = 0
    for _ in range(substeps):  # every sub-step's contacts are appended to one buffer
        cm.call_pd(space_step, space[w], dt)
        last = cm.count(arbiter_ints)[0]
        _arbiters(space[w], chipmunk, scratch, True)
    pend, fill, depth = _collect(w, last // strides[0], bodies, scratch, params, pend, 0, deep)
    if depth > tolerance:  # settle: resolve residual overlap with zero commanded velocity
        settled = False
        for _ in range(max_settle):
            _command(w, rows, slots, turned, bodies, poses, chipmunk, scratch, params, False)
            cm.call_pd(space_step, space[w], dt)
            _arbiters(space[w], chipmunk, scratch, False)
            pend, fill, depth = _collect(w, 0, bodies, scratch, params, pend, fill, deep)
            if depth <= tolerance:
                settled = True
                break
        if not settled:
            return pend, fill, True
    for s in range(w * n, (w + 1) * n):
        if in_space[s]:
            cm.count(head)[0] = 0
            cm.call_pp(get_body, body[s], get_position)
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
