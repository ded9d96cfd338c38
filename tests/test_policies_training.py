"""The trainer protocol's harness: the meter's counts and records, the budget, the clock that leaves the
reports out, and the global generators put back."""

from __future__ import annotations

import random
import time

import numpy as np
import pytest

import swarmpqa
from policies import training
from policies.random import make as make_random

torch = pytest.importorskip("torch")

OPTIONS = dict(n_agents=3, obstacle_density=0.2, max_steps=20)


@pytest.mark.parametrize("autoreset", [True, False])
def test_the_meter_counts_live_agent_steps_periods_and_finished_robots(autoreset):
    venv = swarmpqa.vector_env(3, autoreset=autoreset, **OPTIONS)
    meter = training.EpisodeMeter(venv)
    meter.reset(seed=5)
    rng = np.random.default_rng(0)
    alive_total, period_ends, ended = 0, 0, 0
    for _ in range(120):
        if not autoreset and not venv.alive.any(axis=1).all():
            meter.reset_worlds(~venv.alive.any(axis=1))
        before = venv.alive
        _, _, term, trunc, infos = meter.step(rng.integers(6, size=(3, 3)))
        assert (infos["alive"] == before).all()
        alive_total += int(before.sum())
        period_ends += int(infos["period_end"].sum())
        ended += int((before.any(axis=1) & ~venv.alive.any(axis=1)).sum()) if not autoreset else \
            int(infos["_final_obs"].sum())
        assert ((term | trunc) == infos["period_end"]).all()  # crashes end periods here
    assert meter.agent_steps == alive_total and meter.periods == ended > 3
    assert len(meter.finished) == period_ends
    assert meter.started == len(meter.tasks) and meter.periods <= meter.started <= meter.periods + 3
    per_period = {}
    for row in meter.finished:
        per_period.setdefault(row["period"], set()).add(row["robot"])
        assert row["outcome"] in ("goal", "collision", "timeout") and 1 <= row["steps"] <= 20
        assert row["success"] == (row["outcome"] == "goal")
    complete = [p for p, robots in per_period.items() if robots == {0, 1, 2}]
    assert len(complete) == meter.periods  # every finished world episode has all its robots' rows
    starts, goals = meter.tasks[0]
    assert starts.shape == goals.shape == (3, 2)


def test_the_session_stops_at_the_budget_and_its_clock_leaves_the_reports_out():
    seen = []

    def slow_report(progress, snapshot):
        seen.append(progress)
        time.sleep(0.05)

    session = training.Session(swarmpqa.vector_env(2, **OPTIONS), budget=50, callback=slow_report)
    session.env.reset(seed=0)
    session.report(lambda env: None)
    while not session.done:
        session.env.step(np.zeros((2, 3), np.int64))
        session.report(lambda env: None)
    assert seen[0].agent_steps == 0 and seen[0].updates == 0 and seen[-1].agent_steps >= 50
    assert [p.updates for p in seen] == list(range(len(seen)))
    assert seen[-1].seconds < 0.05 * (len(seen) - 1)  # the sleeps in the reports are not training time


def _walker(session, seed, stop_early=False):
    """A trainer whose 'update' is one random step of every world (to test the harness, not learning)."""
    venv = session.env
    venv.reset()
    rng = np.random.default_rng(seed)

    def snapshot(env):
        return make_random(env, seed=seed)

    session.report(snapshot)
    while not session.done and not stop_early:
        venv.step(rng.integers(6, size=(venv.num_envs, venv.n_agents)))
        session.report(snapshot)
    return snapshot


def test_train_runs_a_registered_trainer_and_checks_it_spent_the_budget(monkeypatch):
    from swarmpqa import policy as registry

    def entry(trainer):
        return registry.PolicyEntry("policies.random:make", trainer, lambda budget, num_envs, n_agents: None)

    monkeypatch.setitem(registry._REGISTRY, "walker", entry(_walker))
    venv = swarmpqa.vector_env(2, tasks=lambda w: (7, {}), **OPTIONS)
    venv.reset(seed=1)
    reports = []
    result = training.train("walker", venv, 3, 40, lambda p, s: reports.append(p))
    assert result.progress == reports[-1] and result.progress.agent_steps >= 40
    assert len(result.tasks) == result.progress.periods + 2  # every world began one more than it ended
    monkeypatch.setitem(registry._REGISTRY, "quitter", entry(lambda s, seed: _walker(s, seed, stop_early=True)))
    with pytest.raises(RuntimeError, match="before its budget"):
        training.train("quitter", swarmpqa.vector_env(1, **OPTIONS), 0, 40, lambda p, s: None)
    with pytest.raises(ValueError, match="has no trainer"):
        training.train("apf", venv, 0, 10, lambda p, s: None)
    with pytest.raises(ValueError, match="budget"):
        training.train("walker", venv, 0, 0, lambda p, s: None)
    assert training.trainable() == ("mappo", "sb3_ppo", "dqn", "walker", "quitter")


def test_isolated_rngs_seed_the_global_generators_and_put_them_back():
    random.seed(1)
    np.random.seed(1)  # noqa: NPY002 - the global generator is what this tests
    torch.manual_seed(1)
    before = (random.random(), np.random.random(), torch.rand(1).item())  # noqa: NPY002
    random.seed(1)
    np.random.seed(1)  # noqa: NPY002
    torch.manual_seed(1)
    draws = []
    for _ in range(2):
        with training.isolated_rngs(42):
            draws.append((random.random(), np.random.random(), torch.rand(1).item()))  # noqa: NPY002
    assert draws[0] == draws[1]
    assert (random.random(), np.random.random(), torch.rand(1).item()) == before  # noqa: NPY002
