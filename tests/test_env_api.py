"""The env contract: PettingZoo conformance, spaces, infos, and clear errors that leave state untouched."""

import copy
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import swarmpqa
from swarmpqa import SwarmEnv
from swarmpqa.config import config_from_kwargs


def make(**kw):
    kw.setdefault("n_agents", 4)
    kw.setdefault("max_steps", 300)
    return swarmpqa.parallel_env(**kw)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def test_pettingzoo_parallel_api():
    # the API test resets with options={"options": 1}: an env made to ignore unknown keys takes it
    parallel_api_test(make(unknown_reset_options="warn"), num_cycles=400)
    parallel_api_test(make(lifelong=True, crash_ends_period=False, max_steps=150, unknown_reset_options="warn"),
                      num_cycles=200)
    with pytest.raises(ValueError, match=r"unknown reset options \['options'\]"):
        parallel_api_test(make(), num_cycles=10)


def test_unknown_reset_option_is_refused_and_changes_nothing():
    env, twin = make(), make()
    env.reset(seed=3)
    twin.reset(seed=3)
    with pytest.raises(ValueError, match=r"unknown reset options \['keepmap'\]; known: .*keep_map"):
        env.reset(seed=4, options={"keepmap": True})
    act = {a: 1 for a in env.agents}
    a, b = env.step(act), twin.step(act)
    assert all(np.array_equal(a[0][k], b[0][k]) for k in a[0])
    with pytest.warns(UserWarning, match="ignoring unknown reset options"):
        make(unknown_reset_options="warn").reset(seed=0, options={"keepmap": True})
    with pytest.raises(ValueError, match="unknown_reset_options"):
        make(unknown_reset_options="loud")


def test_pettingzoo_seed_test():
    parallel_seed_test(lambda: make(obstacle_density=0.2))


def test_paper_sensor_layout_passes_the_api_tests():
    parallel_api_test(make(sensor_layout="paper", obstacle_density=0.2, unknown_reset_options="warn"), num_cycles=300)
    parallel_seed_test(lambda: make(sensor_layout="paper", obstacle_density=0.2))
    env = make(sensor_layout="paper")
    assert env.config.sensors.layout == "paper" and env.obs_layout.front_rays == (1, 2, 3, 4, 5)
    assert env.observation_space(env.possible_agents[0]).shape == (make().obs_layout.size,)


def test_aec_wrapper_passes_the_aec_api_test():
    api_test(swarmpqa.aec_env(n_agents=3, max_steps=200, unknown_reset_options="warn"), num_cycles=300)


def test_spaces_built_once_and_named_layout():
    env = make()
    a = env.possible_agents[0]
    assert env.observation_space(a) is env.observation_space(a)
    assert env.action_space(a).n == 6
    assert env.observation_space(a).shape == (env.obs_layout.size,)
    obs, _ = env.reset(seed=1)
    parts = env.obs_layout.split(obs[a])
    assert set(parts) == {"ranges", "hit_kind", "heading", "speed", "goal", "neighbors", "neighbor_mask"}
    assert parts["ranges"].shape == (7,) and parts["neighbors"].shape == (4, 4)
    np.testing.assert_allclose(parts["heading"], [np.cos(env.headings[0]), np.sin(env.headings[0])], atol=1e-6)
    batch = np.stack(list(obs.values()))
    assert env.obs_layout.split(batch)["goal"].shape == (4, 3)


def test_observations_inside_the_space_every_step():
    env = make(n_agents=6, obstacle_density=0.2, max_steps=400)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents:
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), (a, steps)
        obs, *_ = env.step({a: int(rng.integers(6)) for a in env.agents})
        steps += 1
    assert steps > 0


def test_infos_carry_terms_events_and_metrics():
    env = make(n_agents=6)
    env.reset(seed=5)
    rng = np.random.default_rng(1)
    ended = set()
    while env.agents:
        _, rew, term, trunc, infos = env.step({a: int(rng.integers(6)) for a in env.agents})
        for a, info in infos.items():
            assert set(info["reward_terms"]) == {"static", "dynamic", "goal", "task"}
            w = env.config.rewards.weight_map
            assert rew[a] == pytest.approx(sum(w[k] * v for k, v in info["reward_terms"].items()))
            assert -1.0 <= info["reward_terms"]["static"] <= 0.0
            if term[a] or trunc[a]:
                m = info["metrics"]
                assert m["outcome"] == info["outcome"] in ("goal", "collision", "timeout")
                assert m["success"] == (m["outcome"] == "goal")
                if m["outcome"] == "collision":
                    assert info["events"] and m["partner"] in ("wall", "obstacle", "robot")
                ended.add(a)
            else:
                assert "metrics" not in info
    assert ended == set(env.possible_agents)


def snapshot(env):
    return (copy.deepcopy(env.agents), env.positions.copy(), env.headings.copy(), env.num_steps,
            env.velocities.copy())


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ({"robot_0": 7}, "robot_0"),
        ({"robot_0": -1}, "robot_0"),
        ({"robot_0": 1.0}, "robot_0"),
        ({"robot_0": float("nan")}, "robot_0"),
        ({"robot_0": True}, "robot_0"),
        ({"robot_0": "left"}, "robot_0"),
        ({"robot_0": np.array([0.5])}, "robot_0"),
        ({"robot_9": 0}, "robot_9"),
        ({"intruder": 0}, "intruder"),
    ],
)
def test_invalid_actions_raise_and_leave_state_unchanged(bad, match):
    env = make()
    env.reset(seed=0)
    before = snapshot(env)
    acts = {a: 0 for a in env.agents}
    acts.update(bad)
    with pytest.raises(ValueError, match=match):
        env.step(acts)
    after = snapshot(env)
    assert before[0] == after[0] and before[3] == after[3]
    for x, y in zip(before[1:3] + before[4:], after[1:3] + after[4:]):
        np.testing.assert_array_equal(x, y)
    env.step({a: 0 for a in env.agents})  # still usable


def test_missing_action_and_finished_agent():
    env = make(n_agents=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="robot_1"):
        env.step({"robot_0": 0})
    with pytest.raises(ValueError, match="mapping|dict"):
        env.step([0, 0])
    rng = np.random.default_rng(0)
    done = None
    while env.agents and done is None:
        _, _, term, trunc, _ = env.step({a: int(rng.integers(6)) for a in env.agents})
        done = next((a for a in term if term[a] or trunc[a]), None)
    if env.agents and done is not None:
        with pytest.raises(ValueError, match=done):
            env.step({**{a: 0 for a in env.agents}, done: 0})


def test_numpy_integer_actions_are_accepted():
    env = make(n_agents=2)
    env.reset(seed=0)
    env.step({"robot_0": np.int64(1), "robot_1": np.array(2)})


def test_unknown_agent_space_and_bad_reset_options():
    env = make()
    with pytest.raises(ValueError, match="ghost"):
        env.observation_space("ghost")
    with pytest.raises(ValueError, match="starts"):
        env.reset(seed=0, options={"starts": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="goals"):
        env.reset(seed=0, options={"goals": np.full((4, 2), np.nan)})
    with pytest.raises(ValueError, match="render_mode"):
        swarmpqa.parallel_env(render_mode="ascii")
    with pytest.raises(RuntimeError, match="reset"):
        make().step({})


def test_components_are_passed_in():
    from swarmpqa.rewards import RewardTerms
    from swarmpqa.scenarios import make_scenario

    cfg = config_from_kwargs(n_agents=3, max_steps=50)
    terms = RewardTerms(cfg)
    env = SwarmEnv(cfg, scenario=make_scenario("circle_swap"), reward_terms=terms)
    env.reset(seed=0)
    assert env.reward_terms is terms
    centre = np.array([300.0, 200.0])
    np.testing.assert_allclose(env.goals - centre, -(env.positions - centre), atol=1e-9)


def test_keep_map_and_curriculum_options():
    env = make(n_agents=1, obstacle_density=0.1)
    env.reset(seed=0)
    obstacles = env.world.obstacles
    for d in (40.0, 120.0, 250.0):
        env.reset(options={"keep_map": True, "start_distance": d})
        assert env.world.obstacles == obstacles
        assert np.linalg.norm(env.positions[0] - env.goals[0]) == pytest.approx(d, rel=0.06, abs=4.0)
    env.reset(options={"keep_map": True, "starts": [[50.0, 50.0]], "goals": [[60.0, 60.0]]})
    np.testing.assert_allclose(env.positions[0], [50.0, 50.0])


def test_lifelong_gives_new_goals():
    env = make(n_agents=1, obstacle_density=0.0, lifelong=True, max_steps=400)
    env.reset(seed=0, options={"starts": [[100.0, 200.0]], "goals": [[130.0, 200.0]], "headings": [0.0]})
    arrivals = 0
    while env.agents:
        _, _, term, _, infos = env.step({"robot_0": 0})
        if infos["robot_0"]["outcome"] == "goal":
            arrivals += 1
            assert infos["robot_0"]["metrics"]["success"] and not term["robot_0"]
            break
    assert arrivals == 1 and env.agents == ["robot_0"]
    assert not np.allclose(env.goals[0], [130.0, 200.0])


def test_rgb_array_render():
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8
    assert make().render() is None


def test_step_with_no_live_agents_returns_empty_dicts():
    env = make(n_agents=1, obstacle_density=0.0)
    env.reset(seed=0, options={"starts": [[20.0, 200.0]], "goals": [[300.0, 200.0]], "headings": [np.pi]})
    while env.agents:
        env.step({"robot_0": 0})
    assert env.step({}) == ({}, {}, {}, {}, {})


def test_start_distance_is_measured_from_given_goals():
    env = make(n_agents=1, obstacle_density=0.1)
    env.reset(seed=0)
    goal = env.goals.copy()
    for d in (30.0, 90.0, 200.0):
        env.reset(options={"keep_map": True, "goals": goal, "start_distance": d})
        np.testing.assert_array_equal(env.goals, goal)
        assert np.linalg.norm(env.positions[0] - goal[0]) == pytest.approx(d, rel=0.06, abs=4.0)


def test_bad_reset_option_leaves_the_rng_untouched():
    a, b = make(), make()
    a.reset(seed=3)
    b.reset(seed=3)
    with pytest.raises(ValueError, match="headings"):
        a.reset(options={"headings": np.zeros(2)})
    a.reset()
    b.reset()
    np.testing.assert_array_equal(a.positions, b.positions)
