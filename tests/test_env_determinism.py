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
        dict(n_agents=6, obstacle_density=0.2, sensor_layout="paper", crash_ends_period=False, max_steps=10_000),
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


def _totals(options, steps=300):
    """Summed rewards, reward terms and observations of one seeded random-action rollout."""
    env = swarmpqa.parallel_env(**options)
    rng = np.random.default_rng(123)
    env.reset(seed=7)
    reward, obs_sum, terms = 0.0, 0.0, dict.fromkeys(("static", "dynamic", "goal", "task"), 0.0)
    for _ in range(steps):
        obs, rewards, _, _, infos = env.step({a: int(rng.integers(6)) for a in env.agents})
        reward += sum(rewards.values())
        obs_sum += sum(float(np.asarray(o, float).sum()) for o in obs.values())
        for info in infos.values():
            for k in terms:
                terms[k] += info["reward_terms"][k]
    return reward, obs_sum, terms


def test_golden_rollout_of_the_default_sensor_layout():
    """Values recorded before sensor layouts and front-ray rewards existed: the default must not move."""
    reward, obs_sum, terms = _totals(dict(n_agents=6, obstacle_density=0.2, crash_ends_period=False,
                                          max_steps=10_000))
    assert reward == pytest.approx(-300.45157037985837, rel=1e-9)
    assert obs_sum == pytest.approx(20781.674648206008, rel=1e-9)
    assert terms == pytest.approx({"static": -396.73102562233225, "dynamic": -0.5685413695973284,
                                   "goal": 6.163863193346731, "task": -261.33800000000485}, rel=1e-9)


def test_paper_layout_changes_the_readings_not_the_world():
    """Same seed and actions: same maps and starts, other ray directions, so other observations."""
    base = dict(n_agents=6, obstacle_density=0.2, crash_ends_period=False, max_steps=10_000)
    a, b = swarmpqa.parallel_env(**base), swarmpqa.parallel_env(**base, sensor_layout="paper")
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert any(not np.array_equal(oa[k], ob[k]) for k in oa)
