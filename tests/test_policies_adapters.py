"""Tests of policies.adapters: numeric infos and SuperSuit padding of finished robots."""

import numpy as np
import pytest

from policies.adapters import NUMERIC_INFO_KEYS, NumericInfos, numeric_info, padded
from swarmpqa import parallel_env


def test_numeric_info_flattens_reward_terms_and_outcome():
    info = {"reward_terms": {"static": -0.5, "dynamic": 0.0, "goal": 0.2, "task": 1.0}, "events": [],
            "outcome": "goal", "metrics": {"steps": 3}}
    out = numeric_info(info)
    assert list(out) == list(NUMERIC_INFO_KEYS)
    assert out == {"static": -0.5, "dynamic": 0.0, "goal": 0.2, "task": 1.0, "success": 1.0, "collision": 0.0}
    assert numeric_info({})["success"] == 0.0


def test_numeric_infos_wrapper_passes_the_rest_through():
    env = NumericInfos(parallel_env(n_agents=2, obstacle_density=0.0))
    obs, infos = env.reset(seed=0)
    assert set(obs) == set(infos) == {"robot_0", "robot_1"}
    assert all(isinstance(v, float) for i in infos.values() for v in i.values())
    _, rew, _, _, infos = env.step({"robot_0": 0, "robot_1": 0})
    assert all(set(i) == set(NUMERIC_INFO_KEYS) for i in infos.values())
    assert infos["robot_0"]["task"] == pytest.approx(env.unwrapped.config.rewards.step_cost)


def test_padded_env_keeps_finished_robots_with_zero_observations():
    pytest.importorskip("supersuit")
    env = padded(parallel_env(n_agents=2, obstacle_density=0.0, max_steps=20))
    obs, _ = env.reset(seed=0, options={"starts": [[100, 100], [300, 200]], "goals": [[104, 100], [500, 200]],
                                        "headings": [0.0, 0.0]})
    steps = 0
    while env.agents:
        obs, rew, term, trunc, infos = env.step({"robot_0": 0, "robot_1": 0})
        steps += 1
        if 1 < steps <= 20:
            assert set(obs) == {"robot_0", "robot_1"}          # robot_0 finished at step 1 but stays
            assert np.all(obs["robot_0"] == 0) and rew["robot_0"] == 0.0
            assert not np.all(obs["robot_1"] == 0)
    # robot_1 times out at step 20; SuperSuit's black death ends one (empty) step later
    assert steps == 21
    assert all(term.values()) and all(trunc.values())
