"""Config dataclasses: defaults from the paper, round trips, and errors that name the field."""

import dataclasses
import math

import pytest

from swarmpqa.config import (
    FLAT_OPTIONS,
    RobotConfig,
    SensorConfig,
    SwarmConfig,
    WorldConfig,
    config_from_kwargs,
)


def test_defaults_follow_the_paper():
    c = SwarmConfig()
    assert (c.world.width, c.world.height) == (600.0, 400.0)
    assert c.robot.turn_angles_deg == (0.0, -20.0, -40.0, 20.0, 40.0, -180.0)
    assert c.sensors.n_rays == 7 and c.sensors.fov_deg == 180.0
    assert c.max_steps == 5000
    angles = c.sensors.ray_angles
    assert angles[0] == pytest.approx(-math.pi / 2) and angles[-1] == pytest.approx(math.pi / 2)
    assert angles[3] == pytest.approx(0.0)


def test_frozen():
    c = SwarmConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.max_steps = 3  # type: ignore[misc]


def test_dict_round_trip_and_flat_options():
    c = config_from_kwargs(n_agents=8, obstacle_density=0.2, scenario="doorway", max_steps=100, radius=4.0)
    assert c.scenario.n_agents == 8 and c.world.obstacle_density == 0.2
    assert c.scenario.name == "doorway" and c.max_steps == 100 and c.robot.radius == 4.0
    assert SwarmConfig.from_dict(c.to_dict()) == c
    assert c.replace(n_agents=2).scenario.n_agents == 2
    nested = config_from_kwargs(world={"obstacle_density": 0.15}, reward_weights={"task": 2.0})
    assert nested.world.obstacle_density == 0.15 and nested.rewards.weight_map == {"task": 2.0}
    assert "n_agents" in FLAT_OPTIONS and "obstacle_density" in FLAT_OPTIONS


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"radius": -1.0}, "robot.radius"),
        ({"obstacle_density": 0.95}, "world.obstacle_density"),
        ({"obstacle_density": float("nan")}, "world.obstacle_density"),
        ({"n_agents": 5000}, "scenario.n_agents"),
        ({"n_agents": 0}, "scenario.n_agents"),
        ({"n_agents": 2.5}, "scenario.n_agents"),
        ({"max_steps": 0}, "max_steps"),
        ({"d_min": 40.0, "d_max": 30.0}, "sensors.d_max"),
        ({"n_rays": 0}, "sensors.n_rays"),
        ({"scenario": "maze"}, "scenario.name"),
        ({"obstacle_shapes": ("hexagon",)}, "world.obstacle_shapes"),
        ({"n_substeps": 1, "step_length": 20.0}, "robot.n_substeps"),
        ({"reward_weights": {"speed": 1.0}}, "rewards.weights"),
        ({"crash_ends_period": "yes"}, "crash_ends_period"),
    ],
)
def test_impossible_values_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        config_from_kwargs(**kwargs)


def test_unknown_keys_are_rejected():
    with pytest.raises(ValueError, match="unknown option 'colour'"):
        config_from_kwargs(colour="red")
    with pytest.raises(ValueError, match=r"unknown config key world\.'depth'"):
        SwarmConfig.from_dict({"world": {"depth": 3}})
    with pytest.raises(ValueError, match="unknown config key 'physics'"):
        SwarmConfig.from_dict({"physics": {}})


def test_sections_validate_on_their_own():
    with pytest.raises(ValueError, match="world.obstacle_size"):
        WorldConfig(obstacle_size=(50.0, 10.0))
    with pytest.raises(ValueError, match="robot.turn_angles_deg"):
        RobotConfig(turn_angles_deg=())
    with pytest.raises(ValueError, match="sensors.k_neighbors"):
        SensorConfig(k_neighbors=-1)


def test_front_layout_spreads_the_rays_over_the_fov():
    s = SensorConfig()
    assert s.layout == "front"
    assert [round(math.degrees(a), 9) for a in s.ray_angles] == [-90, -60, -30, 0, 30, 60, 90]
    assert s.front_rays == tuple(range(7))  # fov 180: every ray is a front ray
    narrow = SensorConfig(n_rays=5, fov_deg=120.0)
    assert [round(math.degrees(a), 9) for a in narrow.ray_angles] == [-60, -30, 0, 30, 60]
    assert narrow.front_rays == (0, 1, 2, 3, 4)
    wide = SensorConfig(n_rays=9, fov_deg=360.0)  # -180, -135, ..., 180: only +-90 and inside are front
    assert wide.front_rays == (2, 3, 4, 5, 6)
    assert SensorConfig(n_rays=1).ray_angles == (0.0,) and SensorConfig(n_rays=1).front_rays == (0,)


def test_paper_layout_five_front_two_rear():
    s = SensorConfig(layout="paper")
    deg = [round(math.degrees(a), 9) for a in s.ray_angles]
    assert deg == [-150, -90, -45, 0, 45, 90, 150]
    assert deg == sorted(deg)  # rightmost first
    assert s.front_rays == (1, 2, 3, 4, 5)
    assert all(abs(s.ray_angles[i]) <= math.pi / 2 + 1e-12 for i in s.front_rays)
    rear = [i for i in range(s.n_rays) if i not in s.front_rays]
    assert rear == [0, 6] and all(abs(s.ray_angles[i]) > math.pi / 2 for i in rear)


def test_sensor_layout_flat_options_and_round_trip():
    for key in ("sensor_layout", "layout"):
        c = config_from_kwargs(**{key: "paper"})
        assert c.sensors.layout == "paper" and c.sensors.front_rays == (1, 2, 3, 4, 5)
    c = config_from_kwargs(sensor_layout="paper")
    assert SwarmConfig.from_dict(c.to_dict()) == c and c.to_dict()["sensors"]["layout"] == "paper"
    assert SwarmConfig.from_dict({"sensors": {"layout": "paper"}}) == c
    assert c.replace(sensor_layout="front").sensors == SensorConfig()


@pytest.mark.parametrize(
    ("kwargs", "field", "text"),
    [
        ({"sensor_layout": "ring"}, "sensors.layout", "one of ('front', 'paper')"),
        ({"sensor_layout": None}, "sensors.layout", "one of"),
        ({"sensor_layout": "paper", "n_rays": 5}, "sensors.n_rays", "must be 7 with sensors.layout 'paper'"),
        ({"sensor_layout": "paper", "fov_deg": 270.0}, "sensors.fov_deg", "must be 180"),
    ],
)
def test_bad_sensor_layouts_name_the_field(kwargs, field, text):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")) as err:
        config_from_kwargs(**kwargs)
    assert text in str(err.value)
