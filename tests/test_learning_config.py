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


# ------------------------------------------------------------------------------------------ sections
def test_sections_and_flat_names_build_the_same_config():
    from swarmpqa.learning import SafetyConfig, StateConfig

    by_section = LayeredQConfig(safety=SafetyConfig(shield=False), state={"range_edges": (8.0, 20.0)})
    flat = LayeredQConfig(shield=False, range_edges=(8.0, 20.0))
    assert by_section == flat and hash(by_section) == hash(flat)
    assert flat.shield is False and flat.safety.shield is False and flat.state == StateConfig(range_edges=(8.0, 20.0))
    # a flat name over a given section changes that field only
    mixed = LayeredQConfig(safety=SafetyConfig(turnaround="any"), shield=False)
    assert (mixed.shield, mixed.turnaround) == (False, "any")
    assert flat.replace(safety={"turnaround": "any"}) == LayeredQConfig(shield=False, turnaround="any",
                                                                        range_edges=(8.0, 20.0))


def test_every_field_has_one_section_and_reads_flat():
    from dataclasses import fields

    from swarmpqa.learning.config_sections import FLAT_FIELDS, SECTION_OF, SECTIONS

    sections = LayeredQConfig.sections()
    assert list(sections) == ["learning", "selection", "pqa", "safety", "state", "coordination"]
    names = [n for group in sections.values() for n in group]
    assert len(names) == len(set(names)) == len(FLAT_FIELDS) == 44
    c = LayeredQConfig.paper()
    for name in names:
        sec = SECTION_OF[name]
        assert getattr(c, name) == getattr(getattr(c, sec), name)
    for sec, cls in SECTIONS.items():  # each section's docstring says what each of its fields is
        for f in fields(cls):
            assert f"``{f.name}``" in cls.__doc__ or f"``{f.name}=" in cls.__doc__, (sec, f.name)


def test_the_record_is_by_section_and_the_flat_record_still_reads():
    c = LayeredQConfig.paper()
    d = json.loads(json.dumps(c.to_dict()))
    assert set(d) == set(LayeredQConfig.sections()) and d["safety"]["shield"] is False
    assert LayeredQConfig.from_dict(d) == c
    flat = json.loads(json.dumps(c.flat_dict()))
    assert set(flat) == {n for g in LayeredQConfig.sections().values() for n in g}
    assert LayeredQConfig.from_dict(flat) == c
    assert LayeredQConfig.from_dict({"safety": {"shield": False}, "k": 20.0}) == LayeredQConfig(shield=False, k=20.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"safety": {"sheild": False}}, r"unknown LayeredQConfig.safety keys \['sheild'\]"),
    ({"safety": 3}, "LayeredQConfig.safety must be a SafetyConfig or a mapping"),
    ({"gama": 0.5}, r"unknown LayeredQConfig keys \['gama'\]"),
    ({"state": {"static_danger_edges": (10.0,)}, "fixed_static_level": 2}, "LayeredQConfig.fixed_static_level"),
    ({"static_danger_edges": (), "dynamic_edges": (), "override_level": 1}, "LayeredQConfig.override_level"),
])
def test_bad_sections_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LayeredQConfig(**kwargs)
    with pytest.raises(ValueError, match="must come from a mapping|LayeredQConfig.learning must be a mapping"):
        LayeredQConfig.from_dict({"learning": 0.9})


def test_the_readme_lists_the_fields_by_section():
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    for sec, names in LayeredQConfig.sections().items():
        row = next(line for line in readme.splitlines() if line.startswith(f"| `{sec}` |"))
        assert row.endswith(" | " + ", ".join(f"`{n}`" for n in names) + " |"), sec
