"""Runs flown together on a batched env give the results each run gives alone, table for table."""

from __future__ import annotations

import json

import pytest

import swarmpqa
from experiments.crowd.evaluation import without_timings
from experiments.crowd.run import BATCHING, batch_key, run_crowd, run_crowd_batch
from experiments.crowd.spec import CrowdSpec
from experiments.files import json_ready
from experiments.flights import fly


def _canon(result: dict) -> str:
    return json.dumps(json_ready(without_timings(result)), sort_keys=True)


def _spec(strategy="pqa", seed=0, **kw):
    base = dict(policy="layered", strategy=strategy, scenario="random", density=0.2, n_agents=5, seed=seed,
                train_periods=4, eval_episodes=2, max_steps=90, eval_every=0)
    base.update(kw)
    return CrowdSpec(**base)


def test_a_batch_of_mixed_learners_gives_every_run_its_result_alone():
    """Strategies, an ablation arm, per-robot tables, two-phase training, a fixed coordinator, a stochastic
    evaluation, an untrained learner and a recorded episode, all in one batch of one setting."""
    specs = [_spec("pqa", 0, record=True), _spec("pqa", 1), _spec("ra", 0), _spec("pqa_all", 2),
             _spec("pqa", 0, learner="shared_table=False"), _spec("pqa", 3, learner="evaluation=stochastic"),
             _spec("pqa_fixed", 1), _spec("pqa", 0, training="two_phase", phase_one_periods=2),
             _spec("ra", 4, train_periods=0)]
    together = run_crowd_batch(specs)
    for spec, got in zip(specs, together):
        assert _canon(got) == _canon(run_crowd(spec)), spec.label()
    assert together[0]["replay"] is not None and together[1]["replay"] is None
    steps = [r["train_seconds"] for r in together[0]["tables"]["progress"]]
    assert steps == sorted(steps) and steps[-1] > 0  # measured: a share of the batched steps' time


@pytest.mark.parametrize("scenario, n", [("circle_swap", 6), ("doorway", 6)])
def test_crowded_settings_fly_the_same_together(scenario, n):
    specs = [_spec(s, seed, scenario=scenario, n_agents=n, density=0.1) for s in ("pqa", "ra") for seed in (0, 1)]
    for spec, got in zip(specs, run_crowd_batch(specs)):
        assert _canon(got) == _canon(run_crowd(spec))


def test_runs_of_several_settings_fly_the_same_in_one_batch():
    """Settings that differ in their maps only (scenario, density) share one batched env and one learner
    batch per learner configuration; every run still gets its result alone."""
    specs = [_spec("pqa", 0, scenario="random", density=0.1), _spec("ra", 0, scenario="circle_swap", density=0.0),
             _spec("pqa", 1, scenario="random", density=0.3), _spec("ra", 2, scenario="doorway", density=0.1),
             _spec("pqa", 0, scenario="circle_swap", density=0.2)]
    assert len({batch_key(s) for s in specs}) == 1
    for spec, got in zip(specs, run_crowd_batch(specs)):
        assert _canon(got) == _canon(run_crowd(spec)), spec.label()


def test_batching_keys_the_robots_and_step_limit_and_leaves_other_policies_alone():
    assert batch_key(_spec("pqa")) == batch_key(_spec("ra", 3, learner="shield=False"))
    assert batch_key(_spec("pqa")) == batch_key(_spec("pqa", scenario="doorway", density=0.1))
    assert batch_key(_spec("pqa")) != batch_key(_spec("pqa", n_agents=6))
    assert batch_key(_spec("pqa")) != batch_key(_spec("pqa", max_steps=91))
    apf = CrowdSpec("apf", "-", "random", 0.2, 5, 0, 0, 2, 90)
    assert batch_key(apf) is None and BATCHING.key(apf) is None
    with pytest.raises(ValueError, match="one robot count and step limit"):
        run_crowd_batch([_spec(n_agents=5), _spec(n_agents=6)])
    with pytest.raises(ValueError, match="one robot count and step limit"):
        run_crowd_batch([apf])


def test_fly_needs_one_world_per_run_and_the_metrics():
    venv = swarmpqa.vector_env(2, n_agents=3, autoreset=False)
    with pytest.raises(ValueError, match="metrics=True"):
        fly([(0, iter(())), (1, iter(()))], venv)
    three = swarmpqa.vector_env(3, n_agents=3, autoreset=False, metrics=True)
    with pytest.raises(ValueError, match="a multiple of the runs"):
        fly([(0, iter(())), (1, iter(()))], three)


def test_forks_fly_beside_training_in_more_worlds_and_change_nothing_but_the_steps(monkeypatch):
    """A run's evaluations fork into the run's other worlds while it trains on (or fly in its own lane when
    they are all busy: eval_every=1 asks for an evaluation every period, each longer than one): the results
    are the same with 1, 2 or 3 worlds a run, and the batch takes fewer steps with more."""
    from swarmpqa.vector import SwarmVectorEnv

    calls = []
    step = SwarmVectorEnv.step
    monkeypatch.setattr(SwarmVectorEnv, "step", lambda self, a: (calls.append(self.num_envs), step(self, a))[1])
    specs = [_spec("pqa", 0, eval_every=1), _spec("ra", 1, train_periods=6)]
    alone = [_canon(run_crowd(s)) for s in specs]
    steps = []
    for lanes in (1, 2, 3):
        calls.clear()
        got = run_crowd_batch(specs, lanes=lanes)
        assert [_canon(g) for g in got] == alone, lanes
        assert set(calls) == {lanes * len(specs)}
        steps.append(len(calls))
    assert steps[1] < steps[0] and steps[2] <= steps[1], steps
    with pytest.raises(ValueError, match="lanes must be a positive integer"):
        run_crowd_batch(specs, lanes=0)


def test_a_mid_period_snapshot_is_charged_the_training_seconds_before_it():
    """An evaluation point of an agent-step budget is a copy taken mid-period: its ``train_seconds`` are the
    training seconds up to that copy, not to the end of its period -- so they grow with the agent-steps, point
    by point, whichever driver flies the run."""
    spec = _spec("pqa", 0, train_periods=0, budget=700)
    for result in (run_crowd(spec), run_crowd_batch([spec])[0]):
        progress = sorted(result["tables"]["progress"], key=lambda r: r["point"])
        steps = [r["agent_steps"] for r in progress]
        seconds = [r["train_seconds"] for r in progress]
        assert len(progress) >= 3 and steps == sorted(set(steps))
        assert all(0 < a < b for a, b in zip(seconds, seconds[1:])), seconds


def test_agent_step_budgets_fork_their_mid_period_snapshots_the_same_with_any_lanes():
    """The default study's learners train for a budget of agent-steps, evaluated on frozen copies taken
    mid-period (at 128, 256, ... agent-steps); those evaluations fork beside the training that follows:
    every run's result is its result alone, with one lane a run or two."""
    specs = [_spec("pqa", 0, train_periods=0, budget=700), _spec("ra", 1, train_periods=0, budget=700),
             _spec("pqa", 2, train_periods=0, budget=300, scenario="circle_swap", density=0.1)]
    alone = [_canon(run_crowd(s)) for s in specs]
    assert all(len(json.loads(a)["tables"]["progress"]) >= 3 for a in alone)  # 128, 256, ..., the budget
    for lanes in (1, 2):
        assert [_canon(g) for g in run_crowd_batch(specs, lanes=lanes)] == alone, lanes
