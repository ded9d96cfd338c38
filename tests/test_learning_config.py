"""LayeredQConfig: validation naming the field, presets, round trips."""

import json

import pytest

from swarmpqa.learning.config import (
    STRATEGY_NAMES,
    LayeredQConfig,
    canonical_strategy,
    make_config,
    strategy_preset,
)


@pytest.mark.parametrize("field, value", [
    ("gamma", 1.0), ("gamma", -0.1), ("k", 1.0), ("learning_rate", 0.0), ("static_strategy", "softmax"),
    ("epsilon", 1.5), ("rank_decay", 1.0), ("turnaround_deg", 90.0), ("min_prob", 0.0),
    ("range_edges", (30.0, 10.0)), ("range_edges", (0.0,)), ("direction_sectors", 0), ("dynamic_neighbors", 4),
    ("behaviours", ("static", "static")), ("behaviours", ()), ("coordinator", "vote"),
    ("coordinator_reward", {"speed": 1.0}), ("direction_frame", "body"), ("rank_rule", "printed"),
    ("greedy_scope", "some"), ("turnaround", "never"), ("shared_table", 1), ("override_level", 3),
    ("danger_cone_deg", 200.0), ("greedy_fallback", "first"),
    ("fixed_static_level", 3), ("coordinator_prior", -1.0),
])
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"LayeredQConfig.{field}"):
        LayeredQConfig(**{field: value})


def test_defaults_are_the_papers():
    c = LayeredQConfig()
    assert c.gamma == 0.9 and c.learning_rate is None and c.static_strategy == "pqa"
    assert c.behaviours == ("static", "dynamic", "goal") and c.coordinator == "learned"


def test_json_round_trip_and_replace():
    c = LayeredQConfig(range_edges=(8.0, 20.0, 40.0), coordinator_reward={"task": 1.0, "goal": 0.1})
    d = json.loads(json.dumps(c.to_dict()))
    assert LayeredQConfig.from_dict(d) == c
    assert c.replace(gamma=0.5).gamma == 0.5
    with pytest.raises(ValueError, match="unknown"):
        c.replace(gama=0.5)


def test_presets():
    assert strategy_preset("random") == {"static_strategy": "random", "dynamic_strategy": "boltzmann",
                                         "goal_strategy": "boltzmann"}
    assert set(strategy_preset("pqa_all").values()) == {"pqa"}
    assert set(strategy_preset("greedy").values()) == {"greedy"}
    with pytest.raises(ValueError, match="strategy"):
        strategy_preset("ppo")
    c = make_config(strategy="epsilon_greedy", coordinator="fixed", epsilon=0.2)
    assert (c.static_strategy, c.coordinator, c.epsilon) == ("epsilon_greedy", "fixed", 0.2)
    with pytest.raises(ValueError, match="config"):
        make_config(config={"gamma": 0.5})


def test_strategy_vocabulary_aliases_and_fixed_coordinator():
    assert canonical_strategy("random") == "ra" and canonical_strategy("ra") == "ra"
    assert strategy_preset("ra") == strategy_preset("random")
    assert strategy_preset("pqa_fixed") == {**strategy_preset("pqa"), "coordinator": "fixed"}
    assert make_config(strategy="ra_fixed").coordinator == "fixed"
    assert make_config(strategy="ra_fixed", coordinator="learned").coordinator == "learned"
    for name in STRATEGY_NAMES:
        make_config(strategy=name)
    with pytest.raises(ValueError, match="strategy"):
        canonical_strategy("ppo")
