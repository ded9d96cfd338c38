"""Tests of swarmpqa.world._chipmunk: compiled code calls pymunk's chipmunk by address with pymunk's results."""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch as pbatch
from numba import njit

from swarmpqa.world import _chipmunk as cm


@njit(cache=False)
def _step_and_read(space, dt, steps, chipmunk, scratch):
    """``steps`` calls of cpSpaceStep, then the cached arbiters' id words and distances."""
    space_step, each_arbiter, reindex, set_body, get_body, arbiter_iterator = chipmunk
    head, rec, set_velocity, set_pose, get_position, arbiters, arbiter_ints, arbiter_floats = scratch
    for _ in range(steps):
        cm.call_pd(space_step, space, dt)
    cm.count(arbiter_ints)[0] = 0
    cm.count(arbiter_floats)[0] = 0
    cm.call_ppp(each_arbiter, space, arbiter_iterator, arbiters)
    return cm.records(arbiter_ints)[0].copy(), cm.records(arbiter_floats)[1].copy()


def _space():
    space = pymunk.Space()
    space.collision_persistence = 1
    bodies = []
    for x, vx in ((100.0, 4.0), (109.0, -4.0), (300.0, 0.0)):
        body = pymunk.Body(1.0, float("inf"))
        body.position, body.velocity = (x, 50.0), (vx, 0.0)
        space.add(body, pymunk.Circle(body, 5.0))
        bodies.append(body)
    return space, bodies


def test_compiled_steps_and_arbiters_equal_pymunks_own():
    (ours, ours_bodies), (theirs, their_bodies) = _space(), _space()
    ints, floats = _step_and_read(cm.address(ours._space), 0.5, 3, cm.CHIPMUNK, cm.scratch())
    for _ in range(3):
        theirs.step(0.5)
    buf = pbatch.Buffer()
    pbatch.get_space_arbiters(theirs, cm.ARBITER_FIELDS, buf)
    assert [tuple(b.position) for b in ours_bodies] == [tuple(b.position) for b in their_bodies]
    ids = {b.id: i for i, b in enumerate(ours_bodies)}
    their_ids = {b.id: i for i, b in enumerate(their_bodies)}
    want = np.frombuffer(buf.int_buf(), np.uint64).reshape(-1, 3)
    got = ints.reshape(-1, 3)
    assert len(got) == len(want) == 1  # the two touching robots
    assert {ids[int(x)] for x in got[0, :2]} == {their_ids[int(x)] for x in want[0, :2]} == {0, 1}
    np.testing.assert_array_equal(floats, np.frombuffer(buf.float_buf(), np.float64))


def test_each_thread_has_its_own_buffers():
    import threading

    seen = []
    t = threading.Thread(target=lambda: seen.append(cm.scratch()))
    t.start()
    t.join()
    assert seen[0].head != cm.scratch().head and seen[0].records is not cm.scratch().records
