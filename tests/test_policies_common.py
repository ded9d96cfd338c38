"""Tests of policies.common: action mapping, live-agent filtering, the rollout loop."""

import math

import numpy as np
import pytest

from policies.common import (
    check_seed,
    layer_widths,
    live_only,
    nearest_action,
    obs_layout,
    rollout,
    summarise,
    turn_angles,
    wrap_angle,
)
from policies.random import make as make_random
from swarmpqa import parallel_env

TURNS = np.radians([0.0, -20.0, -40.0, 20.0, 40.0, -180.0])


def test_nearest_action_picks_the_closest_turn_on_the_circle():
    assert nearest_action(TURNS, 0.0) == 0
    assert nearest_action(TURNS, math.radians(35)) == 4
    assert nearest_action(TURNS, math.radians(-15)) == 1
    # just left of straight behind is closest to the -180 turn across the wrap-around
    assert nearest_action(TURNS, math.radians(175)) == 5
    assert nearest_action(TURNS, math.radians(-170)) == 5


def test_nearest_action_respects_a_mask_and_ignores_an_empty_one():
    allowed = np.array([False, True, True, True, True, True])
    assert nearest_action(TURNS, 0.0, allowed) in (1, 3)
    assert nearest_action(TURNS, 0.0, np.zeros(6, bool)) == 0


def test_wrap_angle_range():
    a = wrap_angle(np.linspace(-20, 20, 101))
    assert np.all(a >= -math.pi) and np.all(a < math.pi)
    assert np.allclose(np.cos(a), np.cos(np.linspace(-20, 20, 101)))


def test_env_introspection_matches_the_env():
    env = parallel_env(n_agents=2, obstacle_density=0.0)
    assert obs_layout(env) == env.obs_layout
    assert np.allclose(turn_angles(env), env.config.robot.turn_angles)


def test_live_only_drops_agents_that_finished():
    env = parallel_env(n_agents=3, obstacle_density=0.0, max_steps=50)
    env.reset(seed=0, options={"starts": [[100, 100], [300, 200], [500, 300]],
                               "goals": [[104, 100], [400, 200], [500, 200]], "headings": [0, 0, 0]})
    obs, *_ = env.step(dict.fromkeys(env.agents, 0))
    assert set(obs) == {"robot_0", "robot_1", "robot_2"}      # the env reports the finisher once more
    assert "robot_0" not in env.agents                         # ... but it has left
    assert set(live_only(env, obs)) == {"robot_1", "robot_2"}
    assert live_only(None, obs) is obs


def test_check_seed_validates():
    assert check_seed(None) is None and check_seed(np.int64(3)) == 3
    for bad in (-1, 1.5, True, "0"):
        with pytest.raises(ValueError, match="seed"):
            check_seed(bad)


def test_rollout_is_reproducible_and_accounts_for_every_robot():
    env = parallel_env(n_agents=4, obstacle_density=0.1, max_steps=60)
    a = rollout(env, make_random(env, seed=1), episodes=2, seed=5)
    b = rollout(env, make_random(env, seed=1), episodes=2, seed=5)
    assert [r["outcomes"] for r in a] == [r["outcomes"] for r in b]
    assert [r["return"] for r in a] == [r["return"] for r in b]
    for r in a:
        assert r["success"] + r["collision"] + r["timeout"] == pytest.approx(1.0)
        assert 1 <= r["steps"] <= 60
    s = summarise(a)
    assert set(s) == {"steps", "return", "success", "collision", "timeout", "steps_per_s"}
    with pytest.raises(ValueError, match="episodes"):
        rollout(env, make_random(env), episodes=0)


def test_layer_widths_checked_before_allocation():
    assert layer_widths([64, 64], "dqn.hidden") == (64, 64)
    for bad, what in (([], "dqn.hidden"), ([0], r"dqn.hidden\[0\]"), ([65_537], r"dqn.hidden\[0\]"),
                      ([8] * 17, "dqn.hidden"), ([65_536, 65_536], "weights between its layers"),
                      ("64", "dqn.hidden"), ([1.5], r"dqn.hidden\[0\]")):
        with pytest.raises(ValueError, match=what):
            layer_widths(bad, "dqn.hidden")
