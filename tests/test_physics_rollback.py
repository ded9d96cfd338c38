"""Wedged robots: when settling cannot free a robot, it is rolled back to where the step began."""

import numpy as np

import swarmpqa


def test_wedge_found_by_the_fuzz_ends_every_step_free(overlaps):
    # hypothesis found this rollout: a robot driven into a narrowing gap between an obstacle and the wall
    # ended step 234 1.4 units inside the obstacle before robots were rolled back
    env = swarmpqa.parallel_env(n_agents=8, obstacle_density=0.1, scenario="circle_swap", crash_ends_period=False,
                                max_steps=235)
    env.reset(seed=61015)
    rng = np.random.default_rng(61015)
    worst = 0.0
    while env.agents:
        env.step({a: int(rng.integers(6)) for a in env.agents})
        worst = max(worst, max(overlaps(env).values()))
    assert worst < 0.3


def test_roll_back_also_returns_robots_that_took_the_place():
    env = swarmpqa.parallel_env(n_agents=2, obstacle_density=0.0)
    env.reset(seed=0, options={"starts": [[100.0, 100.0], [112.0, 100.0]], "goals": [[300, 300], [400, 300]]})
    w = env.world
    start = w.positions.copy()
    # robot 1 now sits where robot 0 started; robot 0 is "wedged" and goes back (the arrays keep the start)
    for i, xy in ((1, (101.0, 100.0)), (0, (130.0, 100.0))):
        w.bodies[i].position = xy
        w.space.reindex_shapes_for_body(w.bodies[i])
    w.roll_back(np.array([0]))
    pos = np.array([tuple(b.position) for b in w.bodies])
    np.testing.assert_allclose(pos, start)
    np.testing.assert_allclose(w.positions, start)
