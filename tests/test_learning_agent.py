"""LayeredQAgent on the real env: protocol, shrinking swarm, learning flags, determinism, errors."""

import numpy as np
import pytest
from _flights import fly

from swarmpqa import parallel_env
from swarmpqa.learning import LayeredQAgent, make_layered, make_layered_pqa, make_layered_ra
from swarmpqa.policy import Policy, make_policy


def _env(n=4, density=0.1, steps=120, **kw):
    return parallel_env(n_agents=n, obstacle_density=density, max_steps=steps, **kw)


def _episode(env, agent, seed, learn=True, pass_infos=True, options=None):
    """Run one episode; returns the list of per-step action dicts."""
    return fly(env, agent, seed, learn=learn, pass_infos=pass_infos, options=options)


def test_factories_and_registry_build_policies():
    env = _env()
    for name in ("layered", "layered_pqa", "layered_ra"):
        p = make_policy(name, env, seed=0)
        assert isinstance(p, LayeredQAgent) and isinstance(p, Policy)
    assert make_layered_ra(env).config.static_strategy == "random"
    assert make_layered_pqa(env).config.static_strategy == "pqa"
    p = make_layered(env, strategy="pqa_all", coordinator="fixed", shared_table=True, k=20.0)
    assert p.config.dynamic_strategy == "pqa" and p.coordinator.name == "fixed" and p.n_tables == 1
    with pytest.raises(ValueError, match="unknown LayeredQConfig keys"):
        make_layered(env, temperature=3)
    with pytest.raises(ValueError, match="SwarmConfig"):
        make_layered(object())


@pytest.mark.parametrize("pass_infos", [True, False])
def test_acts_only_for_live_robots_until_the_swarm_is_empty(pass_infos):
    env = _env(n=6, density=0.2, steps=150)
    agent = make_layered_pqa(env, seed=1)
    # starts close to the goals: robots arrive (or crash) one after another
    log = _episode(env, agent, seed=3, pass_infos=pass_infos, options={"start_distance": 30.0})
    sizes = [len(a) for a in log]
    assert sizes[0] == 6 and min(sizes) < 6  # robots left on the way
    assert all(isinstance(v, int) and 0 <= v < 6 for step in log for v in step.values())


def test_learning_changes_tables_and_evaluation_freezes_them():
    env = _env()
    agent = make_layered_pqa(env, seed=0)
    _episode(env, agent, seed=0)
    q = agent.qtable.q.copy()
    assert agent.qtable.n.sum() > 0 and np.abs(q).sum() > 0
    assert agent.coordinator.qtable.n.sum() > 0
    agent.train(False)
    _episode(env, agent, seed=1)
    assert np.array_equal(agent.qtable.q, q)


def test_off_policy_updates_every_behaviour_on_policy_only_the_active_one():
    env = _env(steps=60)
    off = make_layered_pqa(env, seed=0)
    on = make_layered_pqa(env, seed=0, off_policy=False)
    _episode(env, off, seed=0)
    _episode(env, on, seed=0)
    agent_steps = off.coordinator.qtable.n.sum()
    assert off.qtable.n.sum() == 3 * agent_steps
    assert on.qtable.n.sum() == on.coordinator.qtable.n.sum()


def test_shared_table_pools_every_robot():
    env = _env(n=5, steps=40)
    agent = make_layered_pqa(env, seed=0, shared_table=True)
    _episode(env, agent, seed=0)
    assert agent.qtable.q.shape[0] == 1
    assert agent.qtable.n.sum() == 3 * agent.coordinator.qtable.n.sum()


def test_seeded_runs_repeat_bit_for_bit():
    runs = []
    for _ in range(2):
        env = _env(n=4, density=0.2, steps=80)
        agent = make_layered_pqa(env, seed=11)
        logs = [_episode(env, agent, seed=s) for s in (5, 6)]
        runs.append((logs, agent.qtable.q.copy(), agent.coordinator.qtable.q.copy()))
    assert runs[0][0] == runs[1][0]
    assert np.array_equal(runs[0][1], runs[1][1]) and np.array_equal(runs[0][2], runs[1][2])
    env = _env(n=4, density=0.2, steps=80)
    other = make_layered_pqa(env, seed=12)
    assert [_episode(env, other, seed=s) for s in (5, 6)] != runs[0][0]


def test_reseed_restarts_the_random_stream():
    env = _env(steps=30)
    agent = make_layered_ra(env, seed=3, coordinator="fixed")
    first = _episode(env, agent, seed=0, learn=False)
    agent.seed(3)
    assert _episode(env, agent, seed=0, learn=False) == first


def test_single_robot_and_subset_of_behaviours():
    env = _env(n=1, density=0.1, steps=100)
    agent = make_layered_pqa(env, seed=0, behaviours=("static", "goal"))
    _episode(env, agent, seed=0)
    assert agent.behaviours == ("static", "goal")
    full = make_layered_pqa(env, seed=0)
    _episode(env, full, seed=0)
    dyn = full.behaviour_table("dynamic")
    assert not dyn[:, 1:].any()  # a lone robot only ever sees the "no neighbour" state


def test_learn_without_act_and_bad_inputs():
    env = _env(n=3, steps=20)
    agent = make_layered_pqa(env, seed=0)
    obs, infos = env.reset(seed=0)
    actions = {a: 0 for a in env.agents}
    nxt, rew, term, trunc, infos = env.step(actions)
    agent.learn(obs, actions, rew, nxt, term, trunc, infos)  # no act before: still fine
    assert agent.qtable.n.sum() == 9
    with pytest.raises(ValueError, match="unknown agent"):
        agent.act({"robot_9": obs["robot_0"]})
    with pytest.raises(ValueError, match="outside"):
        agent.learn(obs, {a: 7 for a in obs}, rew, nxt, term, trunc, infos)
    with pytest.raises(ValueError, match="reward_terms"):
        agent.learn(obs, actions, rew, nxt, term, trunc, {a: {} for a in obs})
    with pytest.raises(ValueError, match="width"):
        agent.act({"robot_0": np.zeros(3)})
    with pytest.raises(ValueError, match="seed"):
        agent.seed(-1)
    with pytest.raises(ValueError, match="config"):
        LayeredQAgent(env.config, env.possible_agents, config={"gamma": 0.5})


def test_describe_lists_every_table():
    agent = make_layered_pqa(_env())
    text = agent.describe()
    assert "8748 states" in text and "coordinator" in text
    assert agent.behaviour_table("goal").shape == (1, 24, 6)  # one table for the swarm
    assert make_layered_pqa(_env(), shared_table=False).behaviour_table("goal").shape == (4, 24, 6)


def test_goal_approach_steers_and_leaves_the_half_turn_to_avoidance():
    env = _env(n=4, density=0.0, steps=60)
    steer = make_layered_pqa(env, seed=0, behaviours=("goal",))
    free = make_layered_pqa(env, seed=0, behaviours=("goal",), goal_max_turn_deg=180.0)
    used = {name: {v for step in _episode(env, p, seed=2) for v in step.values()}
            for name, p in (("steer", steer), ("free", free))}
    assert 5 not in used["steer"] and 5 in used["free"]
    assert steer.rules.goal_turns.tolist() == [True] * 5 + [False]


def test_stochastic_evaluation_draws_from_the_training_strategies_without_learning():
    env = _env(n=4, density=0.1, steps=40)
    picks = {}
    for mode in ("greedy", "stochastic"):
        agent = make_layered_pqa(env, seed=0, behaviours=("goal",), evaluation=mode, shield=False)
        agent.behaviour_table("goal")[..., 0] = 1.0  # straight ahead is best everywhere
        agent.qtable.n[...] = 1  # ... and every action has been tried
        agent.train(False)
        picks[mode] = [v for step in _episode(env, agent, seed=1) for v in step.values()]
        assert (agent.behaviour_table("goal")[..., 1:] == 0).all()  # frozen
    assert set(picks["greedy"]) == {0}
    assert 0.2 < np.mean(np.array(picks["stochastic"]) != 0) < 0.8  # k**Q with k=10: about half straight
    with pytest.raises(ValueError, match="evaluation"):
        make_layered_pqa(env, evaluation="sampled")
