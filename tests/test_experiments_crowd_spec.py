"""Tests of experiments.crowd.spec: validation, canonical names, and seeds shared across methods."""

from __future__ import annotations

import pytest

from experiments.crowd.spec import CrowdSpec, run_seeds


def spec(strategy: str = "pqa", seed: int = 0, **kw) -> CrowdSpec:
    base = {"policy": "layered", "strategy": strategy, "scenario": "random", "density": 0.1, "n_agents": 2,
            "seed": seed, "train_periods": 2, "eval_episodes": 1, "max_steps": 40}
    return CrowdSpec(**{**base, **kw})


def test_spec_validation_and_method_names():
    assert spec().method == "layered:pqa"
    assert spec("random").strategy == "ra" and spec("random") == spec("ra")
    assert CrowdSpec("apf", "-", "random", 0.1, 2, 0, 0, 1, 10).method == "apf"
    for field, value in (("scenario", "maze"), ("density", 0.9), ("n_agents", 0), ("seed", -1),
                         ("eval_episodes", 0), ("max_steps", True), ("eval_every", -1),
                         ("training", "offline"), ("phase_one_periods", 3), ("phase_two", "frozen"),
                         ("learner", "shield=bogus"), ("learner", "shield=False,k=20")):
        with pytest.raises(ValueError, match=field):
            spec(**{field: value})
    with pytest.raises(ValueError, match="takes no strategy"):
        CrowdSpec("apf", "pqa", "random", 0.1, 2, 0, 0, 1, 10)
    with pytest.raises(ValueError, match="strategy"):
        spec("ppo")


def test_variants_are_named_after_their_base_method():
    assert spec(training="two_phase", phase_one_periods=3).method == "layered:pqa+two_phase"
    frozen = spec(training="two_phase", phase_one_periods=3, phase_two="frozen")
    assert frozen.method == "layered:pqa+two_phase(frozen)"
    assert spec(learner="k=20,shield=False").method == "layered:pqa[k=20,shield=False]"
    assert "[" not in spec(learner="shield=False").label()  # file names keep to word characters
    with pytest.raises(ValueError, match="training"):
        CrowdSpec("apf", "-", "random", 0.1, 2, 0, 0, 1, 10, training="two_phase")


def test_doubling_evaluation_schedule():
    assert spec(train_periods=20, eval_every=0).eval_points() == [0, 1, 2, 4, 8, 16, 20]
    assert spec(train_periods=16, eval_every=0).eval_points() == [0, 1, 2, 4, 8, 16]
    assert spec(train_periods=10, eval_every=5).eval_points() == [0, 5, 10]


def test_seeds_shared_across_methods_not_seeds():
    assert run_seeds(spec("pqa")) == run_seeds(spec("ra"))
    assert run_seeds(spec("pqa", seed=1))["map"] != run_seeds(spec("pqa"))["map"]


def test_congestion_sweep_shares_maps_across_agent_counts():
    few, many = run_seeds(spec(n_agents=2)), run_seeds(spec(n_agents=8))
    assert few["map"] == many["map"] and few["eval"] != many["eval"]


def test_eval_points_and_held_out_seeds():
    assert spec(train_periods=10, eval_every=4).eval_points() == [0, 4, 8, 10]
    assert spec(train_periods=0).eval_points() == [0]
    seeds = run_seeds(spec(train_periods=50, eval_episodes=20))
    assert len(seeds["eval"]) == len(set(seeds["eval"])) == 20 and not set(seeds["eval"]) & set(seeds["train"])
    assert run_seeds(spec(eval_every=3)) == run_seeds(spec(eval_every=7))  # the tasks do not depend on K
