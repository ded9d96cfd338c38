"""The probe: counts what the learner does without changing any decision."""

import numpy as np

from swarmpqa import parallel_env
from swarmpqa.learning import make_layered_pqa
from swarmpqa.learning.diagnostics import Probe
from swarmpqa.learning.training import run_period


def _fly(probe: Probe | None, periods: int = 3):
    env = parallel_env(n_agents=3, obstacle_density=0.15, max_steps=80)
    env.reset(seed=0)
    agent = make_layered_pqa(env, seed=0)
    agent.probe = probe
    names = {a: a for a in env.possible_agents}
    stats = [run_period(agent, env, 10 + p, names, {"keep_map": True}) for p in range(periods)]
    return agent, stats


def test_the_probe_changes_nothing_and_counts_every_robot_step():
    probe = Probe()
    agent, stats = _fly(probe)
    plain, plain_stats = _fly(None)
    assert stats == plain_stats
    np.testing.assert_array_equal(agent.qtable.q, plain.qtable.q)
    s = probe.summary()
    assert s["robot_steps"] == sum(probe.active.values()) > 0
    assert abs(sum(v for k, v in s.items() if k.startswith("active_")) - 1.0) < 1e-12
    assert 0.0 <= s["switches_per_step"] <= 1.0
    ended = sum(s[f"{o}s"] for o in ("goal", "collision", "timeout"))
    assert ended == 3 * 3  # every robot of every period ended exactly once
    for o in ("goal", "collision", "timeout"):
        shares = [v for k, v in s.items() if k.startswith(f"{o}_under_")]
        if s[f"{o}s"]:
            assert abs(sum(shares) - 1.0) < 1e-12


def test_table_readings_coverage_and_convergence():
    probe = Probe()
    agent, _ = _fly(probe, periods=1)
    first = probe.tables(agent)
    assert np.isnan(first["q_change"])  # nothing to compare with yet
    for b in agent.behaviours:
        assert 0.0 < first[f"coverage_{b}"] <= 1.0
    assert probe.tables(agent)["q_change"] == 0.0  # no learning in between
    probe.clear()
    assert probe.summary()["robot_steps"] == 0.0


def test_an_evaluation_without_learn_calls_gets_its_outcomes_from_end_episode():
    env = parallel_env(n_agents=2, obstacle_density=0.1, max_steps=30)
    obs, infos = env.reset(seed=3)
    agent = make_layered_pqa(env, seed=0)
    agent.train(False)
    agent.probe = probe = Probe()
    outcomes = {}
    while env.agents:
        obs, _, term, trunc, infos = env.step(agent.act(obs, infos))
        outcomes.update({a: i["outcome"] for a, i in infos.items() if i.get("outcome")})
    assert sum(probe.summary()[f"{o}s"] for o in ("goal", "collision", "timeout")) == 0
    probe.end_episode(outcomes)
    s = probe.summary()
    assert sum(s[f"{o}s"] for o in ("goal", "collision", "timeout")) == len(outcomes) == 2
