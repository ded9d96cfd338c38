"""Every registered policy runs on the env through make_policy, with valid actions, in both modes."""

import numpy as np
import pytest

from policies.common import live_only
from swarmpqa import parallel_env
from swarmpqa.policy import Policy, make_policy, registered_policies

STEPS = 300


def _make(name, env, seed):
    try:
        return make_policy(name, env, seed=seed)
    except ImportError as err:  # an optional extra (torch, pyrvo, sb3, torchrl) is not installed
        pytest.skip(f"{name}: {err}")


@pytest.mark.parametrize("name", registered_policies())
def test_policy_drives_the_swarm_with_valid_actions(name):
    env = parallel_env(n_agents=4, obstacle_density=0.1, max_steps=80)
    policy = _make(name, env, seed=0)
    assert isinstance(policy, Policy)
    steps, episode = 0, 0
    for mode in (True, False):  # training (explore, learn), then the study's evaluation mode
        policy.train(mode)
        while steps < (STEPS // 2 if mode else STEPS):
            obs, infos = env.reset(seed=episode)
            policy.reset(obs, infos)
            episode += 1
            while env.agents:
                live = live_only(env, obs)
                actions = policy.act(obs, infos)
                assert set(actions) == set(live), f"{name} must answer exactly for the live agents"
                for a, act in actions.items():
                    assert isinstance(act, (int, np.integer)) and env.action_space(a).contains(int(act))
                nxt, rew, term, trunc, infos = env.step(actions)
                if mode:
                    policy.learn(obs, actions, rew, nxt, term, trunc, infos)
                obs = nxt
                steps += 1
    assert steps >= STEPS


@pytest.mark.parametrize("name", registered_policies())
def test_seeded_policy_is_reproducible_in_evaluation(name):
    runs = []
    for _ in range(2):
        env = parallel_env(n_agents=3, obstacle_density=0.1, max_steps=40)
        policy = _make(name, env, seed=3)
        policy.train(False)
        obs, infos = env.reset(seed=11)
        policy.reset(obs, infos)
        trace = []
        while env.agents:
            actions = policy.act(live_only(env, obs), infos)
            trace.append(sorted(actions.items()))
            obs, _, _, _, infos = env.step(actions)
        runs.append(trace)
    assert runs[0] == runs[1]
