"""Learners stepped together in a LearnerBatch take the actions and leave the tables each takes alone."""

import copy

import numpy as np
import pytest
from _flights import fly

from swarmpqa import parallel_env
from swarmpqa.learning import make_layered
from swarmpqa.learning.batch import LearnerBatch, segments_of

CONFIGS = {
    "pqa": ("pqa", {}),
    "ra": ("ra", {}),
    "pqa_all": ("pqa_all", {}),
    "boltzmann-per-robot": ("boltzmann", {"shared_table": False}),
    "eps-coordinator-mixed-reward": ("pqa", {"coordinator_strategy": "epsilon_greedy", "epsilon": 0.2,
                                             "coordinator_reward": {"task": 1.0, "goal": 0.5}}),
    "pqa-fixed": ("pqa_fixed", {}),
    "stochastic-eval": ("pqa", {"evaluation": "stochastic"}),
    "constant-rate-shared": ("ra", {"learning_rate": 0.2}),
    # the coordinator's table at its own rate (set on its QTable: no config field sets it apart)
    "coordinator-own-rate": ("pqa", {"coordinator_rate": 0.5}),
}


def _envs(k, n_agents=6, density=0.2):
    envs = [parallel_env(n_agents=n_agents, obstacle_density=density, max_steps=60) for _ in range(k)]
    for i, env in enumerate(envs):
        env.reset(seed=50 + i)
    return envs


def _fly_alone(env, agent, seed, training):
    """One episode through the dict methods; the actions of every step."""
    agent.train(training)
    return fly(env, agent, seed, learn=training, options={"keep_map": True})


def _fly_together(envs, batch, slots, seeds, training):
    """The same episodes, all worlds at once through one LearnerBatch: the context of a continuing robot is
    the next-observation context its learner computed in the previous update (as the dict methods keep it)."""
    names = envs[0].possible_agents
    obs = {}
    for env, s in zip(envs, seeds):
        o, _ = env.reset(seed=s, options={"keep_map": True})
        obs[id(env)] = o
    logs = [[] for _ in envs]
    pending = None  # (context, done, lane of each row) of the previous update
    while any(env.agents for env in envs):
        lanes = [k for k, env in enumerate(envs) if env.agents]
        row_lane = np.concatenate([np.full(len(envs[k].agents), k) for k in lanes])
        robots = np.concatenate([[names.index(a) for a in envs[k].agents] for k in lanes]).astype(np.int64)
        row_slot = np.asarray(slots)[row_lane]
        if pending is None or not training:
            x = np.vstack([np.stack([obs[id(envs[k])][a] for a in envs[k].agents]) for k in lanes])
            ctx = batch.context(x, row_slot, robots)
        else:
            ctx = pending[0].take(~pending[1])
        behaviour, acts = batch.select(ctx, row_slot, training)
        x_next, terms, terminal, done = [], [], [], []
        at = 0
        for k in lanes:
            env = envs[k]
            agents = list(env.agents)
            a = {ag: int(v) for ag, v in zip(agents, acts[at:at + len(agents)])}
            logs[k].append(a)
            nxt, _, term, trunc, infos = env.step(a)
            x_next.append(np.stack([nxt[ag] for ag in agents]))
            terms.extend([[infos[ag]["reward_terms"][t] for t in ("static", "dynamic", "goal", "task")]
                          for ag in agents])
            terminal += [term[ag] for ag in agents]
            done += [term[ag] or trunc[ag] for ag in agents]
            obs[id(env)] = nxt
            at += len(agents)
        if training:
            nxt_ctx = batch.context(np.vstack(x_next), row_slot, robots)
            batch.update(ctx, behaviour, acts, np.array(terms, float), nxt_ctx, np.array(terminal), row_slot)
            pending = (nxt_ctx, np.array(done))
    return logs


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_a_batch_of_learners_steps_as_each_learner_alone(name):
    strategy, options = CONFIGS[name]
    options = dict(options)
    coordinator_rate = options.pop("coordinator_rate", None)
    k = 3
    envs = _envs(k)
    alone = [make_layered(envs[i], seed=10 + i, strategy=strategy, **options) for i in range(k)]
    if coordinator_rate is not None:
        for agent in alone:
            agent.coordinator.qtable.learning_rate = coordinator_rate
    together = [copy.deepcopy(a) for a in alone]
    batch = LearnerBatch(together[0], capacity=2 * k)
    slots = [2 * i + 1 for i in range(k)]  # slots out of order and with gaps
    for slot, agent in zip(slots, together):
        batch.attach(slot, agent)
    for episode, training in enumerate((True, True, False, True)):
        seeds = [300 + 7 * episode + i for i in range(k)]
        for agent in together:
            agent.train(training)
        want = [_fly_alone(env, agent, s, training) for env, agent, s in zip(envs, alone, seeds)]
        got = _fly_together(envs, batch, slots, seeds, training)
        assert got == want
    for a, b in zip(alone, together):
        assert np.array_equal(a.qtable.q, b.qtable.q) and np.array_equal(a.qtable.n, b.qtable.n)
        if a.coordinator.learns:
            assert np.array_equal(a.coordinator.qtable.q, b.coordinator.qtable.q)
        assert a.eval_rng.random() == b.eval_rng.random()
        assert a.strategies[0].rng.random() == b.strategies[0].rng.random()


def test_attach_moves_the_tables_and_a_copy_owns_its_own():
    env = _envs(1)[0]
    agent = make_layered(env, seed=0)
    agent.qtable.q[0, 3, 2] = 1.5
    batch = LearnerBatch(agent, capacity=2)
    batch.attach(1, agent)
    assert agent.qtable.q[0, 3, 2] == 1.5 and batch.q_rows[1 * agent.qtable.n_states + 3, 2] == 1.5
    twin = copy.deepcopy(agent)
    twin.qtable.q[0, 3, 2] = -1.0
    assert agent.qtable.q[0, 3, 2] == 1.5
    batch.attach(0, twin)
    assert batch.q_rows[3, 2] == -1.0 and agent.qtable.q[0, 3, 2] == 1.5


def test_batch_rejects_other_configurations_and_bad_rows():
    env = _envs(1)[0]
    batch = LearnerBatch(make_layered(env, seed=0), capacity=2)
    with pytest.raises(ValueError, match="config"):
        batch.attach(0, make_layered(env, seed=0, k=3.0))
    with pytest.raises(ValueError, match="slot"):
        batch.attach(2, make_layered(env, seed=0))
    with pytest.raises(ValueError, match="capacity"):
        LearnerBatch(make_layered(env, seed=0), capacity=0)
    batch.attach(0, make_layered(env, seed=0))
    obs, _ = env.reset(seed=1)
    x = np.stack(list(obs.values())).astype(float)
    x[2, 0] = np.nan
    with pytest.raises(ValueError, match=r"rows \[2\]"):
        batch.context(x, np.zeros(len(x), np.int64), np.arange(len(x)))


def test_segments_are_the_runs_of_equal_slots():
    assert segments_of(np.array([3, 3, 1, 1, 1, 4])).tolist() == [0, 2, 5, 6]
    assert segments_of(np.zeros(0, np.int64)).tolist() == [0]
