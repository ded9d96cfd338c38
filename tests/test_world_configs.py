"""Worlds of one batched env drawing different maps: each follows the single env of its own config."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from swarmpqa import parallel_env, vector_env
from swarmpqa.config import SwarmConfig
from swarmpqa.learning import make_layered
from swarmpqa.learning.batch import LearnerBatch
from swarmpqa.scenarios import make_scenario
from swarmpqa.vector import SwarmVectorEnv
from swarmpqa.world_configs import MAP_FIELDS, check_world_configs, step_part

MAPS = [{"scenario": "random", "obstacle_density": 0.1}, {"scenario": "circle_swap", "obstacle_density": 0.0},
        {"scenario": "random", "obstacle_density": 0.3}, {"scenario": "doorway", "obstacle_density": 0.1}]


def test_the_step_part_forgets_exactly_the_map_fields():
    a = SwarmConfig().replace(obstacle_density=0.3, scenario="doorway", obstacle_size=(10.0, 30.0))
    assert step_part(a) == step_part(SwarmConfig())
    assert step_part(a.replace(max_steps=7)) != step_part(SwarmConfig())
    assert {s for s, _ in MAP_FIELDS} == {"world", "scenario"}


def test_world_configs_that_differ_in_a_step_field_are_refused_by_name():
    base = SwarmConfig()
    with pytest.raises(ValueError, match=r"world_configs\[1\] differs .* in max_steps"):
        check_world_configs(base, [base, base.replace(max_steps=9)], 2)
    with pytest.raises(ValueError, match=r"world_configs\[0\] differs .* in robot.radius"):
        check_world_configs(base, [base.replace(radius=3.0)], 1)
    with pytest.raises(ValueError, match="one config per world"):
        check_world_configs(base, [base], 2)
    with pytest.raises(ValueError, match=r"world_configs\[0\] must be a SwarmConfig"):
        check_world_configs(base, [{"n_agents": 3}], 1)
    with pytest.raises(ValueError, match="not both"):
        SwarmVectorEnv(1, base, scenario=make_scenario("random"), world_configs=[base])
    with pytest.raises(ValueError, match="n_agents"):
        vector_env(2, n_agents=4, world_options=[{}, {"n_agents": 5}])
    with pytest.raises(ValueError, match=r"world_options\[1\]: unknown option 'densty'"):
        vector_env(2, world_options=[{}, {"densty": 0.2}])
    with pytest.raises(ValueError, match=r"world_options\[0\] must be a mapping"):
        vector_env(1, world_options=[0.2])
    with pytest.raises(ValueError, match="world_options must be a sequence of mappings"):
        vector_env(1, world_options={"obstacle_density": 0.2})
    with pytest.raises(ValueError, match=r"world_options\[0\]: .*world.obstacle_density"):
        vector_env(1, world_options=[{"obstacle_density": float("nan")}])


def test_every_world_follows_the_single_env_of_its_own_map_options():
    n, steps = 5, 70
    venv = vector_env(len(MAPS), n_agents=n, max_steps=steps, world_options=MAPS, autoreset=False)
    obs, _ = venv.reset(seed=[11, 12, 13, 14])
    rng = np.random.default_rng(3)
    actions = rng.integers(6, size=(steps, len(MAPS), n))
    outs = [obs]
    for t in range(steps):
        outs.append(venv.step(actions[t])[0])
    for w, options in enumerate(MAPS):
        env = parallel_env(n_agents=n, max_steps=steps, **options)
        o, _ = env.reset(seed=11 + w)
        names = env.possible_agents
        assert np.array_equal(np.stack([o[a] for a in names]), outs[0][w])
        assert venv.world_configs[w].scenario.name == options["scenario"]
        for t in range(steps):
            if not env.agents:
                break
            o, *_ = env.step({a: int(actions[t, w, names.index(a)]) for a in env.agents})
            for a, row in o.items():
                assert np.array_equal(row, outs[t + 1][w, names.index(a)]), (w, t, a)


def test_learners_of_worlds_that_differ_in_their_maps_share_a_learner_batch():
    sparse, dense = parallel_env(n_agents=3, obstacle_density=0.1), parallel_env(n_agents=3, obstacle_density=0.3)
    a, b = make_layered(sparse, seed=0), make_layered(dense, seed=1)
    batch = LearnerBatch(a, capacity=2)
    assert batch.serves(b)
    batch.attach(1, copy.deepcopy(b))
    other = make_layered(parallel_env(n_agents=3, max_steps=9), seed=0)
    assert not batch.serves(other)
    with pytest.raises(ValueError, match="MAP_FIELDS"):
        batch.attach(0, other)
