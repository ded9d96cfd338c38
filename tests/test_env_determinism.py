"""Whole-rollout determinism: same seed and actions give identical observations, rewards and infos.

PettingZoo's own seed test compares little more than the first step; this one compares every step of
long rollouts, in fresh envs and after reusing an env for other episodes.
"""

import numpy as np
import pytest

import swarmpqa


def rollout(env, seed, steps, action_seed=123):
    rng = np.random.default_rng(action_seed)
    obs, infos = env.reset(seed=seed)
    trace = [(obs, infos)]
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            trace.append((obs, infos))
            continue
        acts = {a: int(rng.integers(6)) for a in env.agents}
        trace.append(env.step(acts))
    return trace


def assert_same(t1, t2):
    assert len(t1) == len(t2)
    for k, (a, b) in enumerate(zip(t1, t2)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert x.keys() == y.keys(), k
            for agent in x:
                if isinstance(x[agent], np.ndarray):
                    np.testing.assert_array_equal(x[agent], y[agent], err_msg=f"step {k} {agent}")
                else:
                    assert x[agent] == y[agent], (k, agent)


@pytest.mark.parametrize(
    "options",
    [
        dict(n_agents=6, obstacle_density=0.1, crash_ends_period=False, lifelong=True, max_steps=10_000),
        dict(n_agents=4, obstacle_density=0.2, max_steps=150),
        dict(n_agents=8, scenario="doorway", obstacle_density=0.1, crash_ends_period=False, max_steps=10_000),
    ],
)
def test_long_rollouts_repeat_exactly(options):
    t1 = rollout(swarmpqa.parallel_env(**options), seed=7, steps=600)
    t2 = rollout(swarmpqa.parallel_env(**options), seed=7, steps=600)
    assert_same(t1, t2)


def test_reused_env_repeats_after_reseed():
    opts = dict(n_agents=5, obstacle_density=0.15, crash_ends_period=False, max_steps=10_000)
    env = swarmpqa.parallel_env(**opts)
    first = rollout(env, seed=11, steps=520)
    rollout(env, seed=99, steps=50)  # something else in between
    again = rollout(env, seed=11, steps=520)
    assert_same(first, again)


def test_different_seeds_differ():
    opts = dict(n_agents=3, obstacle_density=0.1)
    a = swarmpqa.parallel_env(**opts)
    b = swarmpqa.parallel_env(**opts)
    a.reset(seed=1)
    b.reset(seed=2)
    assert not np.array_equal(a.positions, b.positions)
