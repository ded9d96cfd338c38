"""The compiled solver step (swarmpqa.world._solver) against its definition in Python over pymunk's API.

:func:`solver_step` below is the control step of :class:`~swarmpqa.world.physics.PhysicsWorld` written
with pymunk's Python objects: headings and velocities set body by body, ``n_substeps`` calls of
``Space.step`` with the cached arbiters read after each, the settle sub-steps while an overlap is deeper
than the tolerance, the positions read back (or the roll-back when settling fails). The kernel calls
chipmunk's C functions directly; both must give the same positions, headings and contacts to the bit, on
crowded worlds where robots push each other, wedge against obstacles and leave the space.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk.batch as pbatch
import pytest

import swarmpqa
from swarmpqa.codes import ROBOT
from swarmpqa.world import _solver
from swarmpqa.world.physics import MAX_SETTLE, SETTLE_TOLERANCE, Contacts, PhysicsWorld


def _arbiter_pairs_and_depth(world: PhysicsWorld, buffer: pbatch.Buffer, first: int) -> tuple[list, float, set]:
    """The body-id pairs of the space's cached arbiters, the deepest overlap among records ``first`` on,
    and the robots in overlaps deeper than the tolerance."""
    pbatch.get_space_arbiters(world.space, _solver.ARBITER_FIELDS, buffer)
    ints = np.frombuffer(buffer.int_buf(), np.uint64).reshape(-1, 3)
    floats = np.frombuffer(buffer.float_buf(), np.float64).reshape(-1, 2)
    robot_of = {b.id: i for i, b in enumerate(world.bodies)}
    pairs = [(int(a), int(b)) for a, b, _ in ints.tolist()]
    deepest, deep = 0.0, set()
    for (a, b, count), (d1, d2) in list(zip(ints.tolist(), floats.tolist()))[first:]:
        d = d1 if count < 2 else min(d1, d2)
        deepest = min(deepest, d)
        if d < -SETTLE_TOLERANCE:
            deep |= {robot_of[x] for x in (a, b) if x in robot_of}
    return pairs, -deepest, deep


def _command(world: PhysicsWorld, moving, headings, speed: float) -> None:
    velocity = {int(i): (speed * math.cos(h), speed * math.sin(h)) for i, h in zip(moving, headings)}
    for i in moving:
        world.headings[i] = headings[list(moving).index(i)]
    for i in np.flatnonzero(world.in_space).tolist():
        body = world.bodies[i]
        body.angle = float(world.headings[i])
        body.velocity = velocity.get(i, (0.0, 0.0)) if speed else (0.0, 0.0)


def solver_step(world: PhysicsWorld, moving: np.ndarray, headings: np.ndarray) -> Contacts:
    """The reference control step (see the module docstring)."""
    substeps = world.config.robot.n_substeps
    dt = 1.0 / substeps
    _command(world, moving, headings, world.config.robot.step_length)
    buffer, pairs = pbatch.Buffer(), []
    for _ in range(substeps):
        world.space.step(dt)
        buffer.clear()
        new, depth, deep = _arbiter_pairs_and_depth(world, buffer, 0)
        pairs += new
    failed = False
    if depth > SETTLE_TOLERANCE:
        failed = True
        for _ in range(MAX_SETTLE):
            _command(world, moving, headings, 0.0)
            world.space.step(dt)
            buffer.clear()
            new, depth, deep = _arbiter_pairs_and_depth(world, buffer, 0)
            pairs += new
            if depth <= SETTLE_TOLERANCE:
                failed = False
                break
    if failed:
        world.roll_back(np.array(sorted(deep), np.int64))
    else:
        for i in np.flatnonzero(world.in_space).tolist():
            world.positions[i] = tuple(world.bodies[i].position)
    owner = {b.id: (ROBOT, i) for i, b in enumerate(world.bodies)}
    owner.update({int(x): (int(k), int(j)) for x, k, j in zip(world.addresses.static_ident[0],
                                                               world.addresses.static_kind[0],
                                                               world.addresses.static_index[0])})
    contacts = Contacts()
    for a, b in pairs:
        for (ka, ia), (kb, ib) in ((owner[a], owner[b]), (owner[b], owner[a])):
            if ka == ROBOT:
                contacts.add(ia, kb, ib)
    return contacts


def _twin_worlds(n: int, density: float, seed: int) -> tuple[PhysicsWorld, PhysicsWorld, np.ndarray]:
    env = swarmpqa.parallel_env(n_agents=n, obstacle_density=density, crash_ends_period=False, width=420.0,
                                height=320.0)
    env.reset(seed=seed)
    base = env.world
    twins = [PhysicsWorld(env.config, base.obstacles, base.positions, base.headings) for _ in range(2)]
    return *twins, np.array([env.config.world.width / 2, env.config.world.height / 2])


@pytest.mark.parametrize(("n", "density", "seed"), [(12, 0.3, 0), (16, 0.2, 1), (6, 0.4, 2)])
def test_the_kernel_step_equals_the_python_step_on_crowded_worlds(n, density, seed):
    fast, slow, centre = _twin_worlds(n, density, seed)
    rng = np.random.default_rng(seed)
    touched = settled = 0
    for t in range(160):
        if t in (60, 110):  # a robot leaves the space (it finished its period)
            i = int(rng.integers(n))
            fast.remove(i)
            slow.remove(i)
        live = np.flatnonzero(fast.in_space)
        moving = live[rng.random(len(live)) < 0.85]
        toward = np.arctan2(*(centre - fast.positions[moving]).T[::-1])  # into the crowd, with noise
        headings = toward + rng.normal(0.0, 0.8, len(moving))
        got, want = fast.step(moving, headings), solver_step(slow, moving, headings)
        assert got.by_robot == want.by_robot, t
        np.testing.assert_array_equal(fast.positions, slow.positions)
        np.testing.assert_array_equal(fast.headings, slow.headings)
        for a, b in zip(fast.bodies, slow.bodies):
            assert tuple(a.position) == tuple(b.position) and a.angle == b.angle
        touched += any(k == ROBOT for s in got.by_robot.values() for k, _ in s)
        settled += len(got.by_robot) > 0
    assert touched > 20 and settled > 40  # the robots did meet each other and the obstacles


def test_a_step_with_more_contacts_than_the_arbiter_buffer_first_holds():
    # 30 robots packed in a small room: hundreds of arbiter records per step grow chipmunk's arrays
    fast, slow, centre = _twin_worlds(30, 0.0, 3)
    rng = np.random.default_rng(3)
    for _ in range(40):
        moving = np.flatnonzero(fast.in_space)
        headings = np.arctan2(*(centre - fast.positions[moving]).T[::-1]) + rng.normal(0.0, 0.2, len(moving))
        got, want = fast.step(moving, headings), solver_step(slow, moving, headings)
        assert got.by_robot == want.by_robot
        np.testing.assert_array_equal(fast.positions, slow.positions)
    assert sum(len(s) for s in got.by_robot.values()) > 60
