"""The contact-free fast path: gliding matches the physics step wherever nothing is within reach."""

import numpy as np

import swarmpqa
from swarmpqa.world.physics import PhysicsWorld


def test_glide_equals_the_solver_step_in_free_space():
    env = swarmpqa.parallel_env(n_agents=4, obstacle_density=0.0)
    starts = np.array([[100.0, 100.0], [300.0, 100.0], [100.0, 300.0], [300.0, 300.0]])
    headings = np.array([0.3, -1.0, 2.0, 3.0])
    worlds = [PhysicsWorld(env.config, [], starts, headings) for _ in range(2)]
    idx = np.arange(4)
    rng = np.random.default_rng(0)
    for _ in range(10):
        new = rng.uniform(-np.pi, np.pi, 4)
        c1 = worlds[0].step(idx, new)
        c2 = worlds[1].glide(idx, new)
        assert not c1.by_robot and not c2.by_robot
        np.testing.assert_allclose(worlds[0].positions, worlds[1].positions, atol=1e-9)
    # the bodies themselves moved too, so the solver continues from the glided state
    c = worlds[1].step(idx, np.zeros(4))
    assert not c.by_robot
    np.testing.assert_allclose([tuple(b.position) for b in worlds[1].bodies], worlds[1].positions, atol=1e-12)


def test_env_glides_only_when_nothing_is_near():
    env = swarmpqa.parallel_env(n_agents=2, obstacle_density=0.0, max_steps=200)
    env.reset(seed=0, options={"starts": [[100.0, 200.0], [500.0, 200.0]], "goals": [[110.0, 60.0], [490, 340]],
                               "headings": [0.0, np.pi]})
    assert env._clear  # 400 units apart, far from the walls
    seen_blocked = False
    while env.agents:
        _, _, _, _, infos = env.step({a: 0 for a in env.agents})
        if not env._clear:
            seen_blocked = True
            break
    assert seen_blocked  # head-on robots come within two steps of each other before they touch
