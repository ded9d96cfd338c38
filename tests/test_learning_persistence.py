"""Checkpoints: round trip (tables and random stream), corrupt and mismatched files give clear errors
and leave the learner untouched."""

import numpy as np
import pytest

from swarmpqa import parallel_env
from swarmpqa.checkpoint import read_checkpoint, slot_paths, write_checkpoint
from swarmpqa.learning import make_layered_pqa
from swarmpqa.learning.persistence import FORMAT, STEM, agent_state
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
    meta, _ = read_checkpoint(tmp_path / "ckpt", STEM, FORMAT)
    assert meta["versions"]["numpy"] == np.__version__ and meta["config"]["learning"]["gamma"] == 0.9
    assert [p.name for p in sorted((tmp_path / "ckpt").iterdir())] == ["layered_q.0.ckpt"]


def test_a_checkpoint_with_the_flat_config_record_still_loads(tmp_path):
    # checkpoints written before the config had sections hold it by flat field name
    env, agent = _trained(tmp_path)
    meta, arrays = agent_state(agent)
    meta["config"] = agent.config.flat_dict()
    assert "gamma" in meta["config"] and "learning" not in meta["config"]
    write_checkpoint(tmp_path / "flat", STEM, FORMAT, meta, arrays)
    other = make_layered_pqa(env, seed=99)
    other.load(tmp_path / "flat")
    assert np.array_equal(other.qtable.q, agent.qtable.q)
    assert run_period(other, env, 7, NAMES) == run_period(agent, env, 7, NAMES)
    meta["config"] = {**agent.config.flat_dict(), "rank_decay": 0.5}  # a flat record of another learner
    write_checkpoint(tmp_path / "other", STEM, FORMAT, meta, arrays)
    with pytest.raises(ValueError, match="rank_decay"):
        make_layered_pqa(env).load(tmp_path / "other")
    meta["config"] = {"gama": 0.9}
    write_checkpoint(tmp_path / "bad", STEM, FORMAT, meta, arrays)
    with pytest.raises(ValueError, match="not a LayeredQConfig.*gama"):
        make_layered_pqa(env).load(tmp_path / "bad")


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


def _tables(agent):
    return [agent.qtable.q.copy(), agent.qtable.n.copy(), agent.coordinator.qtable.q.copy(),
            [g.bit_generator.state for g in (agent.strategies[0].rng, agent.coordinator.strategy.rng)]]


def _untouched(agent, before):
    after = _tables(agent)
    for x, y in zip(before[:3], after[:3]):
        np.testing.assert_array_equal(x, y)
    assert before[3] == after[3]


def test_every_flipped_byte_is_caught_and_the_learner_is_untouched(tmp_path):
    env, _ = _trained(tmp_path)
    agent = make_layered_pqa(env, seed=1)
    before = _tables(agent)
    slot = slot_paths(tmp_path / "ckpt", STEM)[0]
    good = slot.read_bytes()
    rng = np.random.default_rng(0)
    for pos in [*rng.integers(0, 400, 20), *rng.integers(400, len(good), 40)]:  # header and data bytes
        data = bytearray(good)
        data[int(pos)] ^= 1 << int(rng.integers(8))
        slot.write_bytes(bytes(data))
        with pytest.raises(ValueError, match="no intact checkpoint"):
            agent.load(tmp_path / "ckpt")
        _untouched(agent, before)
    slot.write_bytes(good[: len(good) // 2])
    with pytest.raises(ValueError, match="checksum"):
        agent.load(tmp_path / "ckpt")
    with pytest.raises(ValueError, match="no intact checkpoint"):
        agent.load(tmp_path / "nowhere")
    _untouched(agent, before)


@pytest.mark.parametrize("attack", ["nan_coordinator", "bad_generator", "negative_counts", "wrong_shape",
                                    "extra_array", "pretrained_string"])
def test_bad_content_under_a_valid_checksum_is_rejected_before_anything_changes(tmp_path, attack):
    env, trained = _trained(tmp_path)
    meta, arrays = agent_state(trained)
    arrays = {k: v.copy() for k, v in arrays.items()}
    if attack == "nan_coordinator":
        arrays["coordinator.q"][0, 0, 0] = np.nan
    elif attack == "bad_generator":
        meta["generators"][-1] = {"bit_generator": "PCG64", "state": {"state": "x"}}
    elif attack == "negative_counts":
        arrays["behaviours.n"][0, 0, 0] = -1
    elif attack == "wrong_shape":
        arrays["behaviours.q"] = arrays["behaviours.q"][:, :-1]
    elif attack == "extra_array":
        arrays["payload"] = np.zeros(3)
    else:
        meta["pretrained"] = "yes"
    write_checkpoint(tmp_path / "bad", STEM, FORMAT, meta, arrays)
    agent = make_layered_pqa(env, seed=1)
    before = _tables(agent)
    with pytest.raises(ValueError, match="layered-Q checkpoint"):
        agent.load(tmp_path / "bad")
    _untouched(agent, before)
