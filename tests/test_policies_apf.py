"""Tests of policies.apf: the field on synthetic observations, then the policy in the env."""

import math

import numpy as np
import pytest

from policies.apf import APFConfig, APFPolicy, make
from policies.common import rollout, summarise
from policies.random import make as make_random
from swarmpqa import parallel_env
from swarmpqa.codes import HIT_OBSTACLE

ENV = parallel_env(n_agents=2, obstacle_density=0.0)
LAYOUT = ENV.obs_layout
SL = LAYOUT.slices


def obs(goal_deg=0.0, goal_dist=0.3, ranges=None, kinds=None):
    """A synthetic observation: free field unless ``ranges`` (world units) / ``kinds`` say otherwise."""
    o = np.zeros(LAYOUT.size, np.float32)
    o[SL["ranges"]] = 1.0 if ranges is None else np.asarray(ranges) / LAYOUT.max_range
    if kinds is not None:
        o[SL["hit_kind"]] = kinds
    o[SL["heading"]] = (1.0, 0.0)
    g = math.radians(goal_deg)
    o[SL["goal"]] = (math.cos(g), math.sin(g), goal_dist)
    return o


def policy(**cfg):
    return make(ENV, seed=0, **({"noise": 0.0} | cfg))


def test_free_field_follows_the_goal_bearing():
    p = policy()
    assert p.act({"robot_0": obs(0)})["robot_0"] == 0          # straight
    assert p.act({"robot_0": obs(35)})["robot_0"] == 4          # +40
    assert p.act({"robot_0": obs(-22)})["robot_0"] == 1         # -20


def test_obstacle_ahead_pushes_the_robot_aside():
    ranges = np.full(7, 80.0)
    ranges[3] = 4.0                                            # an obstacle 4 units dead ahead
    ranges[4] = 12.0                                           # ... extending a little to the left
    kinds = np.where(ranges < 80, HIT_OBSTACLE, 0)
    o = obs(0, ranges=ranges, kinds=kinds)
    p = policy()
    f = p.force(o[None])[0]
    assert f[0] < 1.0 and f[1] < 0                             # pushed back and to the right
    act = p.act({"robot_0": o})["robot_0"]
    assert act in (1, 2, 5)                                    # a right turn or a reversal, never straight
    assert not p.safe_actions(o[None])[0, 0]                   # the straight move is flagged unsafe


def test_reverses_only_for_a_force_from_behind_and_never_twice_in_a_row():
    p = policy()
    behind = {"robot_0": obs(180)}
    assert p.act(behind)["robot_0"] == 5
    assert p.act(behind)["robot_0"] != 5                        # no second reversal in a row
    assert p.act(behind)["robot_0"] == 5
    p.reset({})
    assert p.act({"robot_0": obs(120)})["robot_0"] == 4         # behind-left, outside the cone: turn left


def test_neighbour_straight_ahead_is_avoided():
    o = obs(0)
    nb = np.zeros((LAYOUT.k_neighbors, 4), np.float32)
    nb[0] = (12.0 / 80.0, 0.0, -1.0, 0.0)                      # 12 units ahead, coming at us
    o[SL["neighbors"]] = nb.ravel()
    o[SL["neighbor_mask"]] = (1, 0, 0, 0)[: LAYOUT.k_neighbors]
    p = policy()
    assert not p.safe_actions(o[None])[0, 0]
    assert p.act({"robot_0": o})["robot_0"] != 0


def test_noise_is_seeded():
    o = {f"robot_{i}": obs(10 * i) for i in range(2)}
    a = [make(ENV, seed=4, noise=0.5).act(o) for _ in range(2)]
    assert a[0] == a[1]


def test_beats_random_in_the_env_using_only_observations():
    env = parallel_env(n_agents=8, obstacle_density=0.1, max_steps=300)
    apf = summarise(rollout(env, make(env, seed=0), episodes=2, seed=0))
    rnd = summarise(rollout(env, make_random(env, seed=0), episodes=2, seed=0))
    assert apf["success"] >= 0.6 and apf["success"] >= rnd["success"] + 0.4
    assert apf["collision"] <= 0.15


def test_config_validation_and_round_trip(tmp_path):
    with pytest.raises(ValueError, match="apf.k_rep"):
        APFConfig(k_rep=-1.0)
    with pytest.raises(ValueError, match="apf.influence"):
        APFConfig(influence=0.0)
    with pytest.raises(ValueError, match="unknown apf option"):
        make(ENV, gain=2.0)
    p = policy(k_rep=0.7)
    p.save(tmp_path)
    policy(k_rep=0.7).load(tmp_path)
    with pytest.raises(ValueError, match="config"):
        policy().load(tmp_path)
    assert isinstance(p, APFPolicy)


def _random_observations(layout, n=400, seed=0):
    rng = np.random.default_rng(seed)
    o = rng.uniform(0, 1, (n, layout.size)).astype(np.float32)
    o[:, layout.slices["hit_kind"]] = rng.integers(0, 4, (n, layout.n_rays))
    o[:, layout.slices["neighbor_mask"]] = rng.integers(0, 2, (n, layout.k_neighbors))
    return o


def test_front_layout_behaviour_is_unchanged():
    """Golden values recorded before the sensor layouts existed (all seven rays in front, all bracket)."""
    o = _random_observations(LAYOUT)
    p = policy()
    assert p.safe_actions(o).sum(axis=0).tolist() == [320, 322, 321, 327, 323, 396]
    acts = p.act({f"robot_{i}": o[i] for i in range(len(o))})
    a = np.array([acts[f"robot_{i}"] for i in range(len(o))])
    assert np.bincount(a, minlength=6).tolist() == [16, 16, 146, 32, 145, 45]
    assert a[:30].tolist() == [4, 2, 4, 2, 4, 4, 5, 4, 2, 0, 4, 4, 3, 4, 2, 4, 2, 2, 2, 4, 2, 5, 4, 4, 2, 4, 4, 3,
                               2, 2]


PAPER_ENV = parallel_env(n_agents=2, obstacle_density=0.0, sensor_layout="paper")
PL = PAPER_ENV.obs_layout  # rays -150, -90, -45, 0, 45, 90, 150; front rays 1..5


def paper_obs(ranges, kinds, goal_deg=0.0):
    o = np.zeros(PL.size, np.float32)
    o[PL.slices["ranges"]] = np.asarray(ranges) / PL.max_range
    o[PL.slices["hit_kind"]] = kinds
    o[PL.slices["heading"]] = (1.0, 0.0)
    g = math.radians(goal_deg)
    o[PL.slices["goal"]] = (math.cos(g), math.sin(g), 0.3)
    return o


def test_paper_layout_safety_uses_the_front_rays_only():
    p = make(PAPER_ENV, seed=0, noise=0.0)
    assert p.front.tolist() == [1, 2, 3, 4, 5]
    # obstacles touching both rear rays: every forward move is still safe, and the field pushes forward
    rear = np.full(7, 80.0)
    rear[[0, 6]] = 1.0
    o = paper_obs(rear, np.where(rear < 80, HIT_OBSTACLE, 0))
    assert p.safe_actions(o[None])[0].all()
    f = p.force(o[None])[0]
    assert f[0] > 1.0 and abs(f[1]) < 1e-9                     # goal ahead plus a push from behind
    assert p.act({"robot_0": o})["robot_0"] == 0
    # an obstacle 4 units dead ahead (ray 3, 0 degrees) blocks the straight move and the small turns
    ahead = np.full(7, 80.0)
    ahead[3] = 4.0
    o = paper_obs(ahead, np.where(ahead < 80, HIT_OBSTACLE, 0))
    safe = p.safe_actions(o[None])[0]
    assert not safe[0] and not safe[1] and not safe[3]         # 0, -20, +20 lie between rays -45..45
    assert p.act({"robot_0": o})["robot_0"] != 0
    # -40 / +40 are bracketed by (-45, 0) / (0, 45): the 0-degree reading makes them unsafe too
    assert not safe[2] and not safe[4] and safe[5]             # only the reversal is left


def test_paper_layout_apf_reaches_goals_in_the_env():
    env = parallel_env(n_agents=8, obstacle_density=0.1, max_steps=300, sensor_layout="paper")
    apf = summarise(rollout(env, make(env, seed=0), episodes=2, seed=0))
    rnd = summarise(rollout(env, make_random(env, seed=0), episodes=2, seed=0))
    assert apf["success"] >= 0.6 and apf["success"] >= rnd["success"] + 0.4
    assert apf["collision"] <= 0.15
