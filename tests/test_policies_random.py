"""Tests of policies.random."""

import numpy as np
import pytest

from policies.random import RandomPolicy, make
from swarmpqa import parallel_env

OBS = {f"robot_{i}": np.zeros(3, np.float32) for i in range(6)}


def test_same_seed_same_actions_other_seed_other_actions():
    p, q, r = RandomPolicy(6, seed=1), RandomPolicy(6, seed=1), RandomPolicy(6, seed=2)
    seq = [p.act(OBS) for _ in range(20)]
    assert seq == [q.act(OBS) for _ in range(20)]
    assert seq != [r.act(OBS) for _ in range(20)]
    p.seed(1)
    assert p.act(OBS) == seq[0]


def test_actions_are_uniform_over_the_action_space():
    p = RandomPolicy(6, seed=0)
    counts = np.bincount([v for _ in range(1000) for v in p.act(OBS).values()], minlength=6)
    assert counts.sum() == 6000
    # each action's share within 4 standard deviations of 1/6 (sd = sqrt(6000 * 1/6 * 5/6) ~ 29)
    assert np.all(np.abs(counts - 1000) < 4 * 29)


def test_answers_only_for_live_agents_when_bound_to_an_env():
    env = parallel_env(n_agents=3, obstacle_density=0.0)
    obs, _ = env.reset(seed=0)
    policy = make(env, seed=0)
    env.agents = ["robot_1"]  # as after the other two finished
    assert set(policy.act(obs)) == {"robot_1"}


def test_save_load_round_trip_and_mismatch(tmp_path):
    p = RandomPolicy(6, seed=0)
    p.save(tmp_path / "ck")
    RandomPolicy(6).load(tmp_path / "ck")
    with pytest.raises(ValueError, match="n_actions"):
        RandomPolicy(4).load(tmp_path / "ck")
    with pytest.raises(ValueError, match="cannot read"):
        RandomPolicy(6).load(tmp_path / "missing")


def test_validation():
    with pytest.raises(ValueError, match="n_actions"):
        RandomPolicy(0)
    with pytest.raises(ValueError, match="seed"):
        RandomPolicy(6, seed=-3)
    env = parallel_env(n_agents=2, obstacle_density=0.0)
    with pytest.raises(ValueError, match="no options"):
        make(env, temperature=1.0)
