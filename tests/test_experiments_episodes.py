"""Tests of experiments.episodes: the tidy rows of one episode, and frozen copies for evaluation."""

from __future__ import annotations

import swarmpqa
from experiments.episodes import frozen_copy, run_episode
from swarmpqa.policy import make_policy


def _env(n=2):
    return swarmpqa.parallel_env(n_agents=n, obstacle_density=0.1, max_steps=30)


def test_episode_rows_and_team_row():
    env = _env()
    ep = run_episode(env, make_policy("apf", env, seed=0), seed=3, record=True)
    assert [r["robot"] for r in ep.robots] == [0, 1] and ep.team["n_robots"] == 2
    assert {r["outcome"] for r in ep.robots} <= {"goal", "collision", "timeout"}
    assert ep.positions.shape[0] == ep.actions.shape[0] + 1 and len(ep.trajectories()) == 2


def test_frozen_copy_evaluates_like_the_original():
    env = _env()
    env.reset(seed=0)
    policy = make_policy("layered", env, seed=1, strategy="pqa")
    policy.train(True)
    for s in (1, 2, 3):
        run_episode(env, policy, seed=s, options={"keep_map": True})
    frozen = frozen_copy(policy, env)
    assert frozen is not policy and not frozen.training and policy.training
    by_copy = run_episode(env, frozen, seed=7, options={"keep_map": True}, learn=False, record=True)
    policy.train(False)  # the original itself, from the same state: the same greedy episode
    by_original = run_episode(env, policy, seed=7, options={"keep_map": True}, learn=False, record=True)
    assert by_copy.robots == by_original.robots and (by_copy.actions == by_original.actions).all()


def test_frozen_copy_shares_the_env_a_policy_holds():
    import pytest

    pytest.importorskip("torch")
    env = _env()
    env.reset(seed=0)
    policy = make_policy("dqn", env, seed=0)
    assert frozen_copy(policy, env).env is env
