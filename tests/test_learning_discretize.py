"""Each discretiser on hand-built observations; the fused encoder equals the discretisers on real ones."""

import math

import numpy as np

from swarmpqa import parallel_env
from swarmpqa.config import SwarmConfig
from swarmpqa.learning.config import LayeredQConfig
from swarmpqa.learning.discretize import (
    CoordinatorDiscretiser,
    DynamicDiscretiser,
    GoalDiscretiser,
    StateEncoder,
    StaticDiscretiser,
    bins,
    sector,
    sector_terms,
)
from swarmpqa.learning.features import FeatureExtractor, SensorGeometry, make_observation, stack_observations

GEO = SensorGeometry.from_config(SwarmConfig())
LAY = GEO.layout
CFG = LayeredQConfig()
NR = GEO.neighbor_range


def feats(*obs):
    return FeatureExtractor(GEO, CFG.dynamic_neighbors, CFG.predict_steps, False)(np.stack(obs).astype(float))


def test_state_counts_match_the_documented_table():
    assert StaticDiscretiser(CFG, 7).n_states == 3 ** 7 * 4 == 8748
    assert StaticDiscretiser(CFG.replace(speed_edges=(0.5,)), 7).n_states == 3 ** 7 * 2 * 4 == 17496
    assert DynamicDiscretiser(CFG, 4).n_states == 49
    assert DynamicDiscretiser(CFG.replace(dynamic_neighbors=2), 4).n_states == 2401
    assert GoalDiscretiser(CFG).n_states == 24
    assert CoordinatorDiscretiser(CFG).n_states == 36


def test_static_state_digits():
    d = StaticDiscretiser(CFG, 7)  # ranges x goal direction (4 sectors: ahead, left, behind, right)
    clear = make_observation(LAY, speed=1.0, heading=0.0)
    r = np.ones(7)
    r[0] = 5.0 / GEO.max_range  # ray 0 close (bin 0), ray 6 at 20 (bin 1)
    r[6] = 20.0 / GEO.max_range
    near = make_observation(LAY, ranges=r, speed=1.0, heading=0.0)
    goal_left = make_observation(LAY, speed=0.2, heading=1.0, goal_bearing=math.pi / 2)
    s = d(feats(clear, near, goal_left))
    all_far = sum(2 * 3 ** i for i in range(7))
    assert s[0] == all_far  # goal ahead: sector 0
    assert s[1] == all_far - 2 * 3 ** 0 - 1 * 3 ** 6
    assert s[2] == all_far + 3 ** 7 * 1  # goal to the left: sector 1; neither speed nor heading counts
    assert (s < d.n_states).all()


def test_static_state_in_the_world_frame_with_speed():
    d = StaticDiscretiser(CFG.replace(direction_frame="world", speed_edges=(0.5,)), 7)
    clear = make_observation(LAY, speed=1.0, heading=0.0)
    slow_north = make_observation(LAY, speed=0.2, heading=math.pi / 2, goal_bearing=1.0)
    s = d(feats(clear, slow_north))
    all_far = sum(2 * 3 ** i for i in range(7))
    assert s[0] == all_far + 3 ** 7 * (1 * 4 + 0)  # speed bin 1, heading sector 0
    assert s[1] == all_far + 3 ** 7 * (0 * 4 + 1)  # speed bin 0, heading sector 1 (north)


def test_dynamic_state_codes():
    d = DynamicDiscretiser(CFG, 4)
    ahead_closing = make_observation(LAY, neighbors=[(15.0 / NR, 0.0, -1.0, 0.0)])
    left_receding = make_observation(LAY, neighbors=[(0.0, 30.0 / NR, 0.0, 1.0)])
    behind_far = make_observation(LAY, neighbors=[(-60.0 / NR, 0.0, 0.0, 0.0)])
    s = d(feats(make_observation(LAY), ahead_closing, left_receding, behind_far))
    # code = 1 + closing + 2 * (distance_bin + 3 * sector)
    assert s.tolist() == [0, 1 + 1 + 2 * (0 + 3 * 0), 1 + 0 + 2 * (1 + 3 * 2), 1 + 0 + 2 * (2 + 3 * 4)]


def test_goal_state():
    d = GoalDiscretiser(CFG)
    diag = GEO.diagonal
    s = d(feats(make_observation(LAY, goal_bearing=0.0, goal_distance=10 / diag),
                make_observation(LAY, goal_bearing=math.pi / 2, goal_distance=50 / diag),
                make_observation(LAY, goal_bearing=-math.radians(30), goal_distance=300 / diag)))
    assert s.tolist() == [0 * 3 + 0, 2 * 3 + 1, 7 * 3 + 2]


def test_coordinator_state_and_levels():
    d = CoordinatorDiscretiser(CFG)
    r = np.ones(7)
    r[3] = 5.0 / GEO.max_range
    o = make_observation(LAY, ranges=r, goal_bearing=math.pi, neighbors=[(30.0 / NR, 0.0, 0.0, 0.0)])
    s = d(feats(o, make_observation(LAY)))
    assert s.tolist() == [(2 * 3 + 1) * 4 + 2, 0]  # static level 2, robot level 1, goal behind
    static, robot = d.levels(s)
    assert static.tolist() == [2, 0] and robot.tolist() == [1, 0]
    st, rb = d.state_levels()
    assert st[s[0]] == 2 and rb[s[0]] == 1


def test_sector_terms_match_the_reference_sector():
    turns = np.random.default_rng(0).random(5000)
    for m in (1, 2, 4, 7, 8):
        total = np.zeros_like(turns)
        for _, t, w in sector_terms("x", m, 1.0):
            total += w * (turns >= t)
        assert (total.astype(int) == sector(turns, m)).all()
    assert bins(np.array([9.99, 10.0, 29.0, 30.0]), (10.0, 30.0)).tolist() == [0, 1, 1, 2]


def test_encoder_equals_every_discretiser_on_env_observations():
    cfg = CFG.replace(dynamic_neighbors=2)
    env = parallel_env(n_agents=12, obstacle_density=0.2, max_steps=100)
    geo = SensorGeometry.from_config(env.config)
    ext = FeatureExtractor(geo, 2, 2.0, True)
    ds = [StaticDiscretiser(cfg, 7), DynamicDiscretiser(cfg, 4), GoalDiscretiser(cfg), CoordinatorDiscretiser(cfg)]
    offsets = [0, 100000, 200000, 0]
    enc = StateEncoder(ds, offsets, ext.columns)
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(1)
    rows = []
    for _ in range(40):
        rows.append(stack_observations(obs, list(obs), geo.layout.size))
        if not env.agents:
            break
        obs, *_ = env.step({a: int(rng.integers(6)) for a in env.agents})
    f = ext(np.concatenate(rows))
    got = enc(f)
    for k, (d, off) in enumerate(zip(ds, offsets)):
        assert (got[:, k] == d(f) + off).all(), d.name
        assert ((got[:, k] - off >= 0) & (got[:, k] - off < d.n_states)).all()
