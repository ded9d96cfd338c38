"""Tests of experiments.crowd.run: a run is a pure function of its spec and returns tidy rows."""

from __future__ import annotations

from experiments import files
from experiments.crowd.evaluation import without_timings
from experiments.crowd.run import run_crowd
from experiments.crowd.spec import CrowdSpec


def _spec(**kw) -> CrowdSpec:
    return CrowdSpec(**{"policy": "layered", "strategy": "pqa", "scenario": "random", "density": 0.1,
                        "n_agents": 2, "seed": 0, "train_periods": 2, "eval_episodes": 1, "max_steps": 40,
                        "eval_every": 1, **kw})


def test_run_is_a_pure_function_of_its_spec():
    spec = _spec(record=True)
    a, b = run_crowd(spec), run_crowd(spec)
    # NaN-free form (NaN != NaN); the training seconds are measured, everything else computed
    assert files.json_ready(without_timings(a)) == files.json_ready(without_timings(b))
    robots = a["tables"]["robots"]
    n_evals = len(spec.eval_points())
    assert spec.eval_points() == [0, 1, 2] and n_evals == 3
    assert len(robots) == spec.n_agents * (spec.train_periods + n_evals * spec.eval_episodes)
    assert {r["phase"] for r in robots} == {"train", "eval"}
    assert len(a["replay"]["actions"]) + 1 == len(a["replay"]["positions"])


def test_fixed_policy_runs_without_training():
    res = run_crowd(_spec(policy="apf", strategy="-", train_periods=0))
    assert {r["phase"] for r in res["tables"]["robots"]} == {"eval"} and res["replay"] is None
    assert {r["period"] for r in res["tables"]["robots"]} == {0}


def _rows(result, phase):
    return [r for r in result["tables"]["robots"] if r["phase"] == phase]


def test_evaluation_does_not_change_training():
    # evaluation flies a deep copy: the training rows are the same whether it evaluates every 10 or 50 periods
    a = run_crowd(_spec(train_periods=50, eval_every=10, max_steps=30))
    b = run_crowd(_spec(train_periods=50, eval_every=50, max_steps=30))
    assert files.json_ready(_rows(a, "train")) == files.json_ready(_rows(b, "train"))
    assert sorted({r["period"] for r in _rows(a, "eval")}) == [0, 10, 20, 30, 40, 50]
    assert sorted({r["period"] for r in _rows(b, "eval")}) == [0, 50]
    for p in (0, 50):  # the common evaluation points evaluate the same policy on the same tasks
        same = [[{k: v for k, v in r.items() if k != "point"} for r in _rows(res, "eval") if r["period"] == p]
                for res in (a, b)]
        assert files.json_ready(same[0]) == files.json_ready(same[1])


def test_evaluation_tasks_are_held_out():
    res = run_crowd(_spec(train_periods=6, eval_episodes=3, eval_every=3))
    assert res["heldout"] == {"eval_tasks": 3, "seen_in_training": 0}
    same = run_crowd(_spec(scenario="doorway", train_periods=2, eval_every=2, density=0.0))
    assert same["heldout"]["seen_in_training"] == 1  # fixed start slots: every task is the training task
