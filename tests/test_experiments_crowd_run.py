"""Tests of experiments.crowd.run: a run is a pure function of its spec and returns tidy rows."""

from __future__ import annotations

from experiments import runner
from experiments.crowd.run import run_crowd
from experiments.crowd.spec import CrowdSpec


def _spec(**kw) -> CrowdSpec:
    return CrowdSpec(**{"policy": "layered", "strategy": "pqa", "scenario": "random", "density": 0.1,
                        "n_agents": 2, "seed": 0, "train_periods": 2, "eval_episodes": 1, "max_steps": 40, **kw})


def test_run_is_a_pure_function_of_its_spec():
    spec = _spec(record=True)
    a, b = run_crowd(spec), run_crowd(spec)
    assert runner.json_ready(a) == runner.json_ready(b)  # NaN-free form: NaN != NaN
    robots = a["tables"]["robots"]
    assert len(robots) == spec.n_agents * (spec.train_periods + spec.eval_episodes)
    assert {r["phase"] for r in robots} == {"train", "eval"}
    assert len(a["replay"]["actions"]) + 1 == len(a["replay"]["positions"])


def test_fixed_policy_runs_without_training():
    res = run_crowd(_spec(policy="apf", strategy="-", train_periods=0))
    assert {r["phase"] for r in res["tables"]["robots"]} == {"eval"} and res["replay"] is None
