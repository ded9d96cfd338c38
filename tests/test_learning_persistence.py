"""Checkpoints: round trip (tables and random stream), corrupt and mismatched files give clear errors."""

import json

import numpy as np
import pytest

from swarmpqa import parallel_env
from swarmpqa.learning import make_layered_pqa
from swarmpqa.learning.persistence import ARRAYS, META
from swarmpqa.learning.training import run_period

NAMES = {f"robot_{i}": f"robot_{i}" for i in range(3)}


def _trained(tmp_path):
    env = parallel_env(n_agents=3, obstacle_density=0.1, max_steps=60)
    agent = make_layered_pqa(env, seed=4)
    for p in range(2):
        run_period(agent, env, p, NAMES)
    agent.save(tmp_path / "ckpt")
    return env, agent


def test_round_trip_restores_tables_and_the_random_stream(tmp_path):
    env, agent = _trained(tmp_path)
    other = make_layered_pqa(env, seed=99)
    other.load(tmp_path / "ckpt")
    assert np.array_equal(other.qtable.q, agent.qtable.q) and np.array_equal(other.qtable.n, agent.qtable.n)
    assert np.array_equal(other.coordinator.qtable.q, agent.coordinator.qtable.q)
    a = run_period(agent, env, 7, NAMES)
    b = run_period(other, env, 7, NAMES)
    assert a == b and np.array_equal(other.qtable.q, agent.qtable.q)
    meta = json.loads((tmp_path / "ckpt" / META).read_text())
    assert meta["versions"]["numpy"] == np.__version__ and meta["config"]["gamma"] == 0.9


def test_mismatched_learner_is_rejected(tmp_path):
    env, _ = _trained(tmp_path)
    with pytest.raises(ValueError, match="rank_decay"):
        make_layered_pqa(env, rank_decay=0.5).load(tmp_path / "ckpt")
    bigger = parallel_env(n_agents=4, obstacle_density=0.1, max_steps=60)
    with pytest.raises(ValueError, match="agents"):
        make_layered_pqa(bigger).load(tmp_path / "ckpt")
    other_sensors = parallel_env(n_agents=3, obstacle_density=0.1, max_range=60.0, d_max=20.0)
    with pytest.raises(ValueError, match="max_range"):
        make_layered_pqa(other_sensors).load(tmp_path / "ckpt")


def test_corrupt_or_missing_files_are_rejected(tmp_path):
    env, _ = _trained(tmp_path)
    agent = make_layered_pqa(env)
    arrays = tmp_path / "ckpt" / ARRAYS
    data = bytearray(arrays.read_bytes())
    data[len(data) // 2] ^= 0xFF
    arrays.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="corrupt"):
        agent.load(tmp_path / "ckpt")
    (tmp_path / "ckpt" / META).write_text("{not json")
    with pytest.raises(ValueError, match="metadata"):
        agent.load(tmp_path / "ckpt")
    (tmp_path / "ckpt" / META).write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(ValueError, match="not a"):
        agent.load(tmp_path / "ckpt")
    with pytest.raises(ValueError, match="cannot read"):
        agent.load(tmp_path / "nowhere")
