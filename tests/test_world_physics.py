"""The pymunk world: no tunnelling, no ending a step inside anything, contact events, fresh spaces."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from swarmpqa import parallel_env
from swarmpqa.codes import HIT_WALL
from swarmpqa.config import SwarmConfig
from swarmpqa.world.geometry import circle, rect
from swarmpqa.world.physics import PhysicsWorld

R = SwarmConfig().robot.radius
TOL = 0.3  # deepest overlap any robot may end a step with
FAR = (30.0, 30.0)  # a goal the robots never reach in these tests
STRAIGHT, TURN_BACK = 0, 5  # action indices: no turn, -180 degrees


def drive(env, actions, steps, overlaps, check=None):
    """Step ``steps`` times with fixed actions; after every step no robot may be inside anything."""
    events = []
    for _ in range(steps):
        act = {a: actions if isinstance(actions, int) else actions[a] for a in env.agents}
        _, _, _, _, infos = env.step(act)
        ov = overlaps(env)
        assert max(ov.values()) < TOL, (env.num_steps, ov)
        events.append({a: infos[a]["events"] for a in infos})
        if check is not None:
            check(env)
    return events


@pytest.mark.parametrize(("start", "heading", "wall", "axis", "limit"), [
    ((560.0, 200.0), 0.0, 1, 0, 600.0),
    ((300.0, 360.0), math.pi / 2, 2, 1, 400.0),
    ((40.0, 200.0), math.pi, 3, 0, 0.0),
    ((300.0, 40.0), -math.pi / 2, 0, 1, 0.0),
])
def test_driving_into_a_wall(layout_env, overlaps, start, heading, wall, axis, limit):
    env, _ = layout_env([], [start], [FAR if wall != 3 else (570.0, 370.0)], [heading],
                        crash_ends_period=False, max_steps=100)
    events = drive(env, STRAIGHT, 30, overlaps)
    # the robot ends against the wall, not beyond it
    assert abs(env.positions[0, axis] - limit) == pytest.approx(R, abs=TOL)
    hits = [e["robot_0"] for e in events if e["robot_0"]]
    assert len(hits) >= 20  # in contact on every step once it arrived
    assert all(h == [{"partner": "wall", "partner_id": wall}] for h in hits)
    # the sonar names the same wall straight ahead
    rd = env.sensor_model.sense(env.geometry, env.positions, env.headings, env.world.in_space, np.array([0]))
    mid = env.config.sensors.n_rays // 2
    assert rd.kinds[0, mid] == HIT_WALL and rd.hit_ids[0, mid] == wall


@pytest.mark.parametrize("heading", [0.0, 0.4, -0.9])
@pytest.mark.parametrize("thickness", [0.5, 2.0])
@pytest.mark.parametrize(("step_length", "n_substeps"), [(5.0, 2), (10.0, 2), (5.0, 1)])
def test_no_tunnelling_through_a_thin_wall(layout_env, overlaps, heading, thickness, step_length, n_substeps):
    slab = rect(300.0, 200.0, thickness, 150.0)
    decoy = circle(100.0, 350.0, 10.0)
    start = (300.0 - 60.0 * math.cos(heading), 200.0 - 60.0 * math.sin(heading))
    env, _ = layout_env([decoy, slab], [start], [FAR], [heading], crash_ends_period=False, max_steps=100,
                        step_length=step_length, n_substeps=n_substeps)

    def same_side(env):
        x, y = env.positions[0]
        if abs(y - 200.0) < 75.0:  # beside the slab: must stay on the near side
            assert x < 300.0 - thickness / 2 - R + TOL

    events = drive(env, STRAIGHT, 40, overlaps, same_side)
    hits = [ev for e in events for ev in e["robot_0"] if ev["partner"] != "wall"]  # it may slide to a wall
    assert hits and all(h == {"partner": "obstacle", "partner_id": 1} for h in hits)


def test_head_on_robots_never_overlap(layout_env, overlaps):
    env, _ = layout_env([], [(250.0, 200.0), (350.0, 200.0)], [FAR, FAR], [0.0, math.pi],
                        crash_ends_period=False, max_steps=100)
    events = drive(env, STRAIGHT, 30, overlaps)
    assert np.linalg.norm(env.positions[0] - env.positions[1]) >= 2 * R - TOL
    hits = [e for e in events if e["robot_0"]]
    assert hits
    for e in hits:
        assert e["robot_0"] == [{"partner": "robot", "partner_id": 1}]
        assert e["robot_1"] == [{"partner": "robot", "partner_id": 0}]


def test_a_column_of_robots_piles_up_against_a_wall(layout_env, overlaps):
    starts = [(470.0 + 16.0 * k, 200.0 + 0.5 * k) for k in range(6)]
    env, _ = layout_env([], starts, [FAR] * 6, [0.0] * 6, crash_ends_period=False, max_steps=100)
    events = drive(env, STRAIGHT, 40, overlaps)
    x = np.sort(env.positions[:, 0])
    assert x[-1] <= 600 - R + TOL
    assert (np.diff(x) >= 0).all()
    partners = {(ev["partner"], ev["partner_id"]) for e in events[-5:] for ev in e["robot_5"]}
    assert ("wall", 1) in partners and any(p == "robot" for p, _ in partners)


def test_squeezed_between_wall_and_obstacle(layout_env, overlaps):
    """A gap narrower than the robot between a circle and the right wall (found by the fuzz test)."""
    blob = circle(575.1138, 126.9111, 18.0417)
    env, _ = layout_env([blob], [(595.0, 150.0)], [FAR], [-1.7], crash_ends_period=False, max_steps=100)
    rng = np.random.default_rng(0)
    for _ in range(40):  # mostly straight into the gap, sometimes a small turn
        env.step({"robot_0": int(rng.choice([0, 0, 0, 1, 3]))})
        env.world.headings[0] = -1.7 + 0.3 * math.sin(env.num_steps)  # keep pointing into the wedge
        assert max(overlaps(env).values()) < TOL, env.num_steps


def test_crowd_in_a_dense_map_never_ends_inside_anything(overlaps):
    env = parallel_env(n_agents=16, obstacle_density=0.25, crash_ends_period=False, max_steps=120)
    env.reset(seed=11)
    rng = np.random.default_rng(11)
    while env.agents:
        env.step({a: int(rng.integers(6)) for a in env.agents})
        ov = overlaps(env)
        assert max(ov.values()) < TOL, (env.num_steps, ov)


def test_touching_then_turning_away_reports_no_contact(layout_env, overlaps):
    env, _ = layout_env([rect(300.0, 200.0, 20.0, 100.0)], [(270.0, 200.0)], [FAR], [0.0],
                        crash_ends_period=False, max_steps=100)
    events = drive(env, STRAIGHT, 6, overlaps)
    assert events[-1]["robot_0"] == [{"partner": "obstacle", "partner_id": 0}]
    away = drive(env, TURN_BACK, 1, overlaps) + drive(env, STRAIGHT, 3, overlaps)
    assert all(e["robot_0"] == [] for e in away)


def test_crash_ends_the_period_and_leaves_the_world(layout_env):
    env, _ = layout_env([], [(580.0, 200.0), (300.0, 200.0)], [FAR, FAR], [0.0, math.pi / 2], max_steps=100)
    n_bodies = len(env.world.space.bodies)
    for _ in range(10):
        _, _, term, _, infos = env.step({a: STRAIGHT for a in env.agents})
        if "robot_0" not in env.agents:
            break
    assert term["robot_0"] and infos["robot_0"]["outcome"] == "collision"
    assert infos["robot_0"]["metrics"]["partner"] == "wall"
    assert not env.world.in_space[0] and env.world.in_space[1]
    assert len(env.world.space.bodies) == len(env.world.space.shapes) == n_bodies - 1
    assert env.world.bodies[0].space is None and env.world.shapes[0].space is None
    # the removed robot no longer moves nor collides
    p = env.positions[0].copy()
    env.step({"robot_1": STRAIGHT})
    np.testing.assert_array_equal(env.positions[0], p)


def _rollout(env, seed, steps=80):
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    pos, events = [], []
    for _ in range(steps):
        if not env.agents:
            break
        _, _, _, _, infos = env.step({a: int(rng.integers(6)) for a in env.agents})
        pos.append(env.positions.copy())
        events.append({a: i["events"] for a, i in infos.items()})
    return np.array(pos), events


def test_fresh_space_per_reset_and_identical_rollouts():
    env = parallel_env(n_agents=10, obstacle_density=0.2, crash_ends_period=False, max_steps=200)
    env.reset(seed=3)
    first = env.world.space
    n_static = len(env.world.obstacles) + 4
    assert len(first.bodies) == 10 + n_static
    assert len(first.shapes) == 10 + n_static
    pos_a, ev_a = _rollout(env, 3)
    assert env.world.space is not first
    _rollout(env, 4)  # something else in between
    pos_b, ev_b = _rollout(env, 3)
    np.testing.assert_array_equal(pos_a, pos_b)
    assert ev_a == ev_b
    assert any(any(e.values()) for e in ev_a)  # there were contacts to compare
    # a new env with the same seed too
    pos_c, ev_c = _rollout(parallel_env(n_agents=10, obstacle_density=0.2, crash_ends_period=False,
                                        max_steps=200), 3)
    np.testing.assert_array_equal(pos_a, pos_c)
    assert ev_a == ev_c


def test_a_kept_map_world_takes_over_the_previous_pymunk_objects_with_a_new_builds_numbers():
    """On a kept map the new world moves the previous one's bodies and shapes into a new space (robots
    reset, their solver bias cleared): every later step equals a world built from scratch, bit for bit."""
    env = parallel_env(n_agents=12, obstacle_density=0.3, crash_ends_period=False, max_steps=200)
    env.reset(seed=5)
    old, cfg = env.world, env.config
    rng = np.random.default_rng(0)
    for _ in range(60):  # a crowded map: contacts leave bias velocities in the bodies
        old.step(np.arange(12), rng.uniform(-np.pi, np.pi, 12))
    old.remove(3)
    starts = env.unwrapped.batch.free[0].main_placeable_centers()[::97][:12]  # new starts on the map
    headings = rng.uniform(-np.pi, np.pi, 12)
    bodies = list(old.bodies)
    kept = PhysicsWorld(cfg, old.obstacles, starts, headings, previous=old)
    fresh = PhysicsWorld(cfg, old.obstacles, starts, headings)
    assert kept.bodies == bodies and not old.space.shapes and not old.space.bodies
    assert len(kept.space.shapes) == len(fresh.space.shapes) == 12 + 4 + len(old.obstacles)
    # pymunk's own records follow the objects: each knows its new space, pymunk's queries and removal work
    assert all(o.space is kept.space for o in [*kept.space.bodies, *kept.space.shapes])
    assert kept.space.point_query_nearest(tuple(starts[0]), 1.0, pymunk.ShapeFilter()).shape is kept.shapes[0]
    old.remove(0)  # the replaced world holds none of its bodies now: removing there leaves the new world be
    assert kept.bodies[0].space is kept.space and len(kept.space.bodies) == 12 + 4 + len(old.obstacles)
    again = PhysicsWorld(cfg, old.obstacles, starts, headings, previous=old)  # nothing left to take: a new build
    assert again.bodies[0] is not kept.bodies[0] and kept.bodies[0].space is kept.space
    seen = 0
    for _ in range(80):
        heads = rng.uniform(-np.pi, np.pi, 12)
        a, b = kept.step(np.arange(12), heads), fresh.step(np.arange(12), heads)
        np.testing.assert_array_equal(kept.positions, fresh.positions)
        assert a.by_robot == b.by_robot
        seen += len(a.by_robot)
    assert seen  # there were contacts to compare


def test_physics_world_direct_step_and_teleport():
    cfg = SwarmConfig()
    world = PhysicsWorld(cfg, [circle(200.0, 200.0, 10.0)], np.array([[100.0, 100.0], [300.0, 300.0]]),
                         np.array([0.0, 0.0]))
    contacts = world.step(np.array([0]), np.array([math.pi / 2]))
    np.testing.assert_allclose(world.positions[0], [100.0, 105.0], atol=1e-9)
    np.testing.assert_allclose(world.positions[1], [300.0, 300.0], atol=1e-9)  # not moving: stays put
    assert world.headings[0] == pytest.approx(math.pi / 2)
    assert contacts.by_robot == {}
    world.teleport(1, np.array([185.0, 200.0]))  # touching the circle's left side
    np.testing.assert_allclose(world.positions[1], [185.0, 200.0])
    contacts = world.step(np.array([1]), np.array([0.0]))
    assert contacts.events(1) == [{"partner": "obstacle", "partner_id": 0}]
    assert world.positions[1, 0] <= 185.0 + 0.05


def test_pymunk_queries_see_the_robots_after_every_step(layout_env):
    """The space's index follows the robots on both paths (solver step and contact-free glide)."""
    import pymunk

    env, _ = layout_env([circle(250.0, 200.0, 20.0)], [(100.0, 200.0), (300.0, 100.0)], [FAR, FAR], [0.0, 0.0],
                        crash_ends_period=False, max_steps=200)
    glided = solved = 0
    for _ in range(40):
        clear = env._clear  # whether this step takes the contact-free path
        env.step({a: STRAIGHT for a in env.agents})
        glided, solved = glided + clear, solved + (not clear)
        for i, body in enumerate(env.world.bodies):
            hit = env.world.space.point_query_nearest(tuple(env.positions[i]), 0.0, pymunk.ShapeFilter())
            assert hit is not None and hit.shape.body is body, (env.num_steps, i)
    assert glided and solved  # both paths were exercised


def test_resets_and_steps_make_no_new_pymunk_buffers(monkeypatch):
    """pymunk never frees a batch Buffer's C arrays: worlds reuse the thread's buffers instead of leaking them."""
    import pymunk.batch

    made = []

    class Counting(pymunk.batch.Buffer):
        def __init__(self) -> None:
            made.append(1)
            super().__init__()

    env = parallel_env(n_agents=6, max_steps=40)
    env.reset(seed=0)  # this thread's buffers exist from here on
    monkeypatch.setattr(pymunk.batch, "Buffer", Counting)
    for k in range(10):
        env.reset(seed=k, options={"keep_map": k % 2 == 1})
        while env.agents:  # robots leave: the space order (and its write records) is rebuilt
            env.step({a: k % 6 for a in env.agents})
    assert made == []


def test_the_trajectory_is_off_by_default_and_bounded():
    env = parallel_env(n_agents=2, lifelong=True, crash_ends_period=False, max_steps=100)
    env.reset(seed=0)
    for _ in range(30):
        env.step({a: 0 for a in env.agents})
    assert len(env.trajectory) == 0
    env = parallel_env(n_agents=2, lifelong=True, crash_ends_period=False, max_steps=100, trajectory_steps=5)
    env.reset(seed=0)
    for _ in range(30):
        env.step({a: 0 for a in env.agents})
    assert len(env.trajectory) == 6
    np.testing.assert_array_equal(env.trajectory[-1], env.positions)
