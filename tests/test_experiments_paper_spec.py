"""Tests of experiments.paper.spec: the curriculum, validation, and seeds shared across strategies."""

from __future__ import annotations

import pytest

from experiments.paper.spec import PaperSpec, task_seeds
from experiments.runner import run_key


def test_curriculum_grows_then_holds():
    spec = PaperSpec("pqa", 0.1, 0, 0, periods=10, first_distance=40.0, final_distance=300.0, ramp=0.5)
    d = [spec.distance(p) for p in range(10)]
    assert d[0] == 40.0 and d[4] == 300.0 and d[-1] == 300.0
    assert all(a < b for a, b in zip(d[:5], d[1:5]))


def test_spec_validation_names_the_field():
    with pytest.raises(ValueError, match="density"):
        PaperSpec("pqa", 0.9, 0, 0)
    with pytest.raises(ValueError, match="strategy"):
        PaperSpec("nope", 0.1, 0, 0)
    with pytest.raises(ValueError, match="first_distance"):
        PaperSpec("pqa", 0.1, 0, 0, first_distance=400.0, final_distance=300.0)
    assert PaperSpec("random", 0.1, 0, 0).strategy == "ra"
    with pytest.raises(ValueError, match="eval_every"):
        PaperSpec("pqa", 0.1, 0, 0, eval_every=0)


def test_eval_points_and_held_out_seeds():
    spec = PaperSpec("pqa", 0.1, 0, 0, periods=50, eval_every=20, eval_episodes=4)
    assert spec.eval_points() == [0, 20, 40, 50]
    seeds = task_seeds(spec)
    assert len(set(seeds["eval"])) == 4 and not set(seeds["eval"]) & set(seeds["periods"])


def test_seeds_are_shared_across_strategies_not_tasks():
    a, b = PaperSpec("pqa", 0.1, 1, 2), PaperSpec("ra", 0.1, 1, 2)
    assert task_seeds(a) == task_seeds(b) and run_key(a) != run_key(b)
    other = task_seeds(PaperSpec("pqa", 0.1, 1, 3))
    assert other["map"] == task_seeds(a)["map"] and other["goal"] != task_seeds(a)["goal"]
