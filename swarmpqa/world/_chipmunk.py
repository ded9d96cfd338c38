"""Calling pymunk's compiled chipmunk from numba kernels, without Python in between.

pymunk ships chipmunk as a cffi library; its functions have C addresses (:data:`CHIPMUNK`), which a
kernel takes as plain integers and calls through the typed pointer casts :func:`call_pd`,
:func:`call_pp` and :func:`call_ppp`. Since the addresses are arguments, not globals, kernels that call
them are cached on disk and the addresses are read at run time (ctypes function pointers as arguments
would do the same, but numba's dispatcher takes ~12 us a call to type them). Every function called
takes pointers and doubles only (no struct by value, so the calls follow every platform's C
convention). Bodies are written and read one at a time through pymunk's batch iterators, whose buffers
(one set per thread) are :class:`Scratch`; :func:`count` and :func:`records` read a batch array's fill
and words in place.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numpy as np
import pymunk.batch as pbatch
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic
from pymunk._chipmunk import ffi, lib


def address(pointer) -> int:
    """The C address of a cffi pointer, as a Python int."""
    return int(ffi.cast("uintptr_t", pointer))


def _function(name: str) -> int:
    return address(ffi.addressof(lib, name))


class Chipmunk(NamedTuple):
    """The C addresses of the chipmunk functions the solver kernel calls (all ``void``)."""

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


class Membership(NamedTuple):
    """The C addresses of the chipmunk functions that move objects between spaces (the add functions return
    their argument, which a kernel's ``void`` call leaves unread)."""

    remove_body: int  # cpSpaceRemoveBody(space, body)
    remove_shape: int  # cpSpaceRemoveShape(space, shape)
    add_body: int  # cpSpaceAddBody(space, body)
    add_shape: int  # cpSpaceAddShape(space, shape)
    update_position: int  # cpBodyUpdatePosition(body, dt)


MEMBERSHIP = Membership(
    remove_body=_function("cpSpaceRemoveBody"), remove_shape=_function("cpSpaceRemoveShape"),
    add_body=_function("cpSpaceAddBody"), add_shape=_function("cpSpaceAddShape"),
    update_position=_function("cpBodyUpdatePosition"))

F, _AF = pbatch.BodyFields, pbatch.ArbiterFields  # F: the body fields
VELOCITY_FIELDS = F.ANGLE | F.VELOCITY
POSE_FIELDS = F.ANGLE | F.POSITION
ARBITER_FIELDS = _AF.BODY_A_ID | _AF.BODY_B_ID | _AF.CONTACT_COUNT | _AF.DISTANCE_1 | _AF.DISTANCE_2
V_LAYOUT, P_LAYOUT = pbatch.get_body_layout(VELOCITY_FIELDS), pbatch.get_body_layout(POSE_FIELDS)
A_LAYOUT = pbatch.get_arbiter_layout(ARBITER_FIELDS)  # the record offsets of these field sets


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
                     for fields in (VELOCITY_FIELDS, POSE_FIELDS, F.POSITION)]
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


@intrinsic
def pointer(typingctx, addr):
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
def call_pd(typingctx, fn, a, x):
    """``fn(a, x)``: cpSpaceStep(space, dt), cpBodyUpdatePosition(body, dt)."""
    if isinstance(fn, types.Integer) and isinstance(a, types.Integer) and isinstance(x, types.Float):
        return types.none(fn, a, x), _codegen("pd")
    return None


@intrinsic
def call_pp(typingctx, fn, a, b):
    """``fn(a, b)``: reindex(space, body), set_body / get_body(body, data), :class:`Membership`'s calls."""
    if all(isinstance(t, types.Integer) for t in (fn, a, b)):
        return types.none(fn, a, b), _codegen("pp")
    return None


@intrinsic
def call_ppp(typingctx, fn, a, b, c):
    """``fn(a, b, c)``: each_arbiter(space, iterator, data)."""
    if all(isinstance(t, types.Integer) for t in (fn, a, b, c)):
        return types.none(fn, a, b, c), _codegen("ppp")
    return None


@njit(cache=True)
def count(array_head):
    """The ``num`` field of a pymunk batch array (int at offset 0), as a writable view."""
    return carray(pointer(array_head), 1, np.int32)


@njit(cache=True)
def records(array_head):
    """The ``num`` records of a pymunk batch array as raw 8-byte words (its ``arr`` pointer at offset 8,
    read now: chipmunk may have moved it while growing the array)."""
    num = carray(pointer(array_head), 1, np.int32)[0]
    arr = carray(pointer(array_head), 2, np.int64)[1]
    return carray(pointer(arr), num, np.uint64), carray(pointer(arr), num, np.float64)
