"""The shared value checks: numpy scalars in, bools/strings/None out, names and limits in every message."""

import numpy as np
import pytest

from swarmpqa import validation as check
from swarmpqa.config import MAX_GRID_CELLS, SwarmConfig, config_from_kwargs
from swarmpqa.learning.config import LayeredQConfig


@pytest.mark.parametrize("x", [1, 2.5, np.int64(3), np.int8(-2), np.float32(0.5), np.float64(7.0), np.uint16(4)])
def test_numbers_accept_python_and_numpy_scalars(x):
    got = check.number(x, "f")
    assert type(got) is float and got == float(x)


@pytest.mark.parametrize("x", [True, np.bool_(False), "3", None, [1.0], float("nan"), float("inf"), np.array([1.0])])
def test_numbers_reject_the_rest_naming_the_field(x):
    with pytest.raises(ValueError, match=r"^sec\.f must be a finite number"):
        check.number(x, "sec.f")


def test_integers_and_ranges():
    assert check.integer(np.int64(8), "n", lo=1) == 8 and type(check.integer(np.int32(8), "n")) is int
    for bad in (True, 2.0, "2", None, np.float64(2.0)):
        with pytest.raises(ValueError, match="n must be an int"):
            check.integer(bad, "n", lo=1)
    with pytest.raises(ValueError, match=r"in \[1, 10\] \(why\), got 11"):
        check.integer(11, "n", lo=1, hi=10, why="why")
    with pytest.raises(ValueError, match=r"in \(0, 1\)"):
        check.number(1.0, "x", lo=0, hi=1, lo_open=True, hi_open=True)


def test_bools_choices_sequences():
    assert check.boolean(np.bool_(True), "b") is True
    for bad in (1, "yes", None, 0.0):
        with pytest.raises(ValueError, match="b must be a bool"):
            check.boolean(bad, "b")
    with pytest.raises(ValueError, match="c must be one of"):
        check.choice(None, "c", ("a",))
    assert check.sequence(np.array([1, 2]), "s", check.number, max_len=3) == (1.0, 2.0)
    for bad in ("123", b"12", {"a": 1}, {1.0}, None, 3, np.zeros((2, 2))):
        with pytest.raises(ValueError, match="s must be a tuple of"):
            check.sequence(bad, "s", check.number, max_len=5)
    with pytest.raises(ValueError, match=r"s\[1\] must be a finite number"):
        check.sequence([1.0, True], "s", check.number, max_len=5)


def test_the_reported_config_attacks_are_rejected_or_accepted():
    c = config_from_kwargs(n_agents=np.int64(8), max_steps=np.int32(100), width=np.float32(600), n_rays=np.int64(5),
                           k_neighbors=np.int16(2), obstacle_density=np.float64(0.1), lifelong=np.bool_(False))
    assert c == config_from_kwargs(n_agents=8, max_steps=100, width=600.0, n_rays=5, k_neighbors=2)
    assert type(c.scenario.n_agents) is int and type(c.world.width) is float
    assert SwarmConfig.from_dict(c.to_dict()) == c
    for kw, field in [({"n_rays": True}, "sensors.n_rays"), ({"k_neighbors": True}, "sensors.k_neighbors"),
                      ({"turn_angles_deg": "123"}, "robot.turn_angles_deg"), ({"n_agents": None}, "scenario.n_agents"),
                      ({"radius": None}, "robot.radius"), ({"scenario": None}, "scenario"),
                      ({"scenario": 3}, "scenario"),
                      ({"obstacle_shapes": "rect"}, "world.obstacle_shapes"), ({"lifelong": 1}, "scenario.lifelong"),
                      ({"reward_weights": None}, "rewards.weights"), ({"world": None}, "world")]:
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            config_from_kwargs(**kw)


def test_memory_sized_fields_are_bounded_before_allocation():
    with pytest.raises(ValueError, match=f"occupancy grid cells\\) must be <= {MAX_GRID_CELLS:,}"):
        config_from_kwargs(width=1e9)
    with pytest.raises(ValueError, match="LayeredQConfig.range_edges must be a tuple of 0..8"):
        LayeredQConfig(range_edges=tuple(float(i) for i in range(1, 20)))


def test_learner_config_takes_numpy_scalars_and_rejects_bools_and_strings():
    c = LayeredQConfig(gamma=np.float32(0.5), direction_sectors=np.int64(2), range_edges=np.array([5.0, 20.0]),
                       shared_table=np.bool_(True))
    assert c == LayeredQConfig(gamma=float(np.float32(0.5)), direction_sectors=2, range_edges=(5.0, 20.0),
                               shared_table=True)
    assert LayeredQConfig.from_dict(c.to_dict()) == c
    for field, value in [("direction_sectors", True), ("gamma", None), ("range_edges", "12"), ("behaviours", "goal"),
                         ("coordinator_reward", None), ("k", "10"), ("learning_rate", True)]:
        with pytest.raises(ValueError, match=f"LayeredQConfig.{field}"):
            LayeredQConfig(**{field: value})


def test_policy_configs_use_the_same_checks():
    from policies.apf import APFConfig

    assert APFConfig(k_att=np.float32(2.0), influence=np.int64(20)) == APFConfig(k_att=2.0, influence=20.0)
    for bad in ({"k_att": True}, {"influence": "20"}, {"safety": 1}, {"noise": None}):
        with pytest.raises(ValueError, match="apf."):
            APFConfig(**bad)
    orca = pytest.importorskip("policies.orca")
    assert orca.ORCAConfig(max_neighbors=np.int64(5)).max_neighbors == 5
    for bad in ({"max_neighbors": True}, {"circle_sides": 10**9}, {"guidance": None}, {"radius": "5"}):
        with pytest.raises(ValueError, match="orca."):
            orca.ORCAConfig(**bad)
    torch_dqn = pytest.importorskip("policies.dqn")
    assert torch_dqn.DQNConfig(buffer_size=np.int64(100), lr=np.float32(0.01)).buffer_size == 100
    with pytest.raises(ValueError, match=r"dqn.buffer_size must be an int in \[1, 10,000,000\]"):
        torch_dqn.DQNConfig(buffer_size=10**9)
    with pytest.raises(ValueError, match="dqn.hidden"):
        torch_dqn.DQNConfig(hidden="64")
