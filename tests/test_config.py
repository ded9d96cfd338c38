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
