"""Features of hand-built observations: world units, robot hits, neighbours, the repulsion directions."""

import math

import numpy as np
import pytest

from swarmpqa.codes import HIT_ROBOT, HIT_WALL
from swarmpqa.config import SwarmConfig
from swarmpqa.learning.features import FeatureExtractor, SensorGeometry, make_observation, stack_observations
from swarmpqa.learning.priors import pqa_case, pqa_ranking

CFG = SwarmConfig()
GEO = SensorGeometry.from_config(CFG)
LAY = GEO.layout
TURNS = GEO.turn_angles


def features(*obs, dynamic_prior=False):
    x = np.stack(obs).astype(np.float64)
    return FeatureExtractor(GEO, 1, 2.0, dynamic_prior)(x)


def ranges_with(**hits):
    """Ranges (fractions of max range) with ray i at ``hits[f"r{i}"]`` world units."""
    r = np.ones(LAY.n_rays)
    for key, d in hits.items():
        r[int(key[1:])] = d / GEO.max_range
    return r


def test_make_observation_round_trips_through_the_layout():
    o = make_observation(LAY, ranges=ranges_with(r3=20.0), heading=1.0, speed=0.5, goal_bearing=-0.3,
                         goal_distance=0.25, neighbors=[(0.5, 0.1, -0.2, 0.0)])
    parts = LAY.split(o)
    assert parts["ranges"][3] == pytest.approx(0.25)
    assert parts["hit_kind"][3] == 2 and parts["hit_kind"][0] == 0
    assert parts["heading"] == pytest.approx([math.cos(1.0), math.sin(1.0)])
    assert parts["neighbor_mask"].tolist() == [1, 0, 0, 0]
    with pytest.raises(ValueError, match="neighbours"):
        make_observation(LAY, neighbors=[(0, 0, 0, 0)] * (LAY.k_neighbors + 1))


def test_columns_in_world_units():
    f = features(make_observation(LAY, ranges=ranges_with(r2=12.0, r5=40.0), speed=0.8, goal_bearing=math.pi / 2,
                                  goal_distance=0.1, heading=math.pi))
    assert f["range2"][0] == pytest.approx(12.0) and f["range5"][0] == pytest.approx(40.0)
    assert f["range0"][0] == pytest.approx(GEO.max_range)
    assert f["min_range"][0] == pytest.approx(12.0)
    assert f["speed"][0] == pytest.approx(0.8)
    assert f["goal_dist"][0] == pytest.approx(0.1 * GEO.diagonal, rel=1e-6)
    assert f["goal_turn"][0] == pytest.approx(0.25)
    assert f["heading_turn"][0] == pytest.approx(0.5)


def test_robot_hits_read_as_clear_for_the_static_behaviour():
    kinds = [0, 0, 0, HIT_ROBOT, 0, 0, 0]
    f = features(make_observation(LAY, ranges=ranges_with(r3=5.0), kinds=kinds))
    assert f["range3"][0] == GEO.max_range and bool(f.static_clear[0])
    f = features(make_observation(LAY, ranges=ranges_with(r3=5.0), kinds=[0, 0, 0, HIT_WALL, 0, 0, 0]))
    assert f["range3"][0] == pytest.approx(5.0) and not f.static_clear[0]


def test_neighbour_columns():
    nr = GEO.neighbor_range
    closing = (20.0 / nr, 0.0, -1.0, 0.0)  # 20 ahead, coming at us
    receding = (0.0, 30.0 / nr, 0.0, 1.0)  # 30 to the left, moving away
    f = features(make_observation(LAY, neighbors=[closing]), make_observation(LAY, neighbors=[receding]),
                 make_observation(LAY))
    assert f["nb_dist0"][:2] == pytest.approx([20.0, 30.0])
    assert f["nb_closing0"].tolist() == [1.0, 0.0, 0.0]
    assert f["nb_present0"].tolist() == [1.0, 1.0, 0.0]
    assert f["nb_turn0"][:2] == pytest.approx([0.0, 0.25])
    assert f["nb_nearest"][:2] == pytest.approx([20.0, 30.0]) and f["nb_nearest"][2] == np.inf
    assert f["nb_dist0"][2] == 0.0  # an empty slot reads 0, so it never looks like a far robot


@pytest.mark.parametrize("hits, case, first", [
    ({}, 1, 0),                                # nothing in view: straight
    ({"r3": 10.0}, 2, 5),                      # wall dead ahead: repulsion straight back, turn around
    ({"r2": 10.0, "r3": 10.0, "r4": 10.0}, 2, 5),
    ({"r0": 10.0, "r1": 15.0}, 3, 4),          # obstacle on the right: repulsion to the left, +40 first
    ({"r1": 8.0, "r2": 12.0}, 3, 4),
    ({"r6": 10.0, "r5": 15.0}, 4, 2),          # obstacle on the left: -40 first
    ({"r5": 8.0, "r4": 12.0}, 4, 2),
])
def test_static_repulsion_gives_the_papers_four_cases(hits, case, first):
    f = features(make_observation(LAY, ranges=ranges_with(**hits)))
    alpha, clear = float(f.static_alpha[0]), bool(f.static_clear[0])
    assert pqa_case(alpha, clear) == case
    assert pqa_ranking(alpha, TURNS, clear)[0] == first
    if case in (3, 4):
        deg = math.degrees(alpha) % 360
        assert (90 <= deg < 165) if case == 3 else (195 < deg <= 270)


def test_dynamic_repulsion_uses_the_predicted_position():
    nr = GEO.neighbor_range
    # a robot 30 ahead and 10 to the right, moving left fast: predicted ahead-left, so repulsion points
    # back-right (case 4) although it is now on the right
    o = make_observation(LAY, neighbors=[(30.0 / nr, -10.0 / nr, 0.0, 3.0)])
    f = features(o, make_observation(LAY), dynamic_prior=True)
    deg = math.degrees(f.dynamic_alpha[0]) % 360
    assert 195 < deg <= 270
    assert not f.dynamic_clear[0] and f.dynamic_clear[1]
    assert "dynamic_turn" in f.columns


def test_stack_observations_checks_width_and_values():
    o = make_observation(LAY)
    x = stack_observations({"a": o, "b": o}, ["b", "a"], LAY.size)
    assert x.shape == (2, LAY.size) and x.dtype == np.float64
    with pytest.raises(ValueError, match="width"):
        stack_observations({"a": o[:-1]}, ["a"], LAY.size)
    bad = o.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        stack_observations({"a": bad}, ["a"], LAY.size)
    assert stack_observations({}, ["a"], LAY.size, fallback={"a": o}).shape == (1, LAY.size)


def test_sensor_geometry_carries_the_front_rays():
    assert GEO.front_rays == tuple(range(7)) == LAY.front_rays
    paper = SensorGeometry.from_config(SwarmConfig.from_dict({"sensors": {"layout": "paper"}}))
    assert paper.front_rays == (1, 2, 3, 4, 5) == paper.layout.front_rays
    assert [round(math.degrees(a)) for a in paper.ray_angles] == [-150, -90, -45, 0, 45, 90, 150]
