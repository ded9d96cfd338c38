"""The array twins of act/learn: the same actions and tables as the dict methods, checked inputs."""

import numpy as np
import pytest

import swarmpqa
from swarmpqa import parallel_env
from swarmpqa.learning import make_layered
from swarmpqa.learning.behaviours import TERMS


def _rows(d, names):
    return np.stack([d[a] for a in names])


@pytest.mark.parametrize("strategy, options", [("pqa", {}), ("ra", {"shared_table": False}), ("pqa_fixed", {}),
                                               ("pqa", {"evaluation": "stochastic"})])
def test_array_methods_take_the_actions_of_the_dict_methods(strategy, options):
    env = parallel_env(n_agents=6, obstacle_density=0.2, max_steps=80)
    by_dict = make_layered(env, seed=5, strategy=strategy, **options)
    by_array = make_layered(env, seed=5, strategy=strategy, **options)
    for episode, training in enumerate((True, True, False)):
        by_dict.train(training)
        by_array.train(training)
        obs, infos = env.reset(seed=episode)
        by_dict.reset(obs, infos)
        buffer = np.zeros((6, env.obs_layout.size), np.float32)  # one buffer, refilled: compared by value
        while env.agents:
            names = list(env.agents)
            robots = np.array([env.agent_index[a] for a in names])
            acts = by_dict.act(obs, infos)
            buffer[:len(names)] = _rows(obs, names)
            got = by_array.act_arrays(buffer[:len(names)], robots)
            assert got.tolist() == [acts[a] for a in names]
            nxt, rew, term, trunc, infos = env.step(acts)
            by_dict.learn(obs, acts, rew, nxt, term, trunc, infos)
            terms = np.array([[infos[a]["reward_terms"][t] for t in TERMS] for a in names])
            by_array.learn_arrays(buffer[:len(names)], got, terms, _rows(nxt, names), _rows(term, names),
                                  _rows(trunc, names), robots)
            obs = nxt
    assert np.array_equal(by_dict.qtable.q, by_array.qtable.q) and np.array_equal(by_dict.qtable.n, by_array.qtable.n)
    if by_dict.coordinator.learns:
        assert np.array_equal(by_dict.coordinator.qtable.q, by_array.coordinator.qtable.q)


def test_the_vector_env_loop_of_the_docstring_follows_the_single_env():
    """World 0 of a vector env seeded s follows the single env reset with s, so the array-driven learner
    takes the actions the dict-driven one takes there."""
    env = parallel_env(n_agents=8, obstacle_density=0.1, max_steps=60)
    venv = swarmpqa.vector_env(1, n_agents=8, obstacle_density=0.1, max_steps=60, autoreset=False)
    by_dict, agent = make_layered(env, seed=2), make_layered(env, seed=2)
    obs, infos = env.reset(seed=9)
    by_dict.reset(obs, infos)
    vobs, _ = venv.reset(seed=9)
    robots, x = np.arange(8), vobs[0]
    steps = 0
    while robots.size:
        acts = agent.act_arrays(x, robots)
        want = by_dict.act(obs, infos)
        assert acts.tolist() == [want[f"robot_{i}"] for i in robots]
        nxt_d, rew, term_d, trunc_d, infos = env.step(want)
        by_dict.learn(obs, want, rew, nxt_d, term_d, trunc_d, infos)
        obs = nxt_d
        full = np.zeros((1, 8), np.int64)
        full[0, robots] = acts
        nxt, _, term, trunc, vinfos = venv.step(full)
        done = term[0, robots] | trunc[0, robots]
        agent.learn_arrays(x, acts, vinfos["reward_terms"][0, robots], nxt[0, robots], term[0, robots],
                           trunc[0, robots], robots)
        robots = robots[~done]
        x = nxt[0, robots]
        steps += 1
    assert not env.agents and steps > 5
    assert np.array_equal(by_dict.qtable.q, agent.qtable.q)


def test_array_methods_reject_bad_input_and_leave_the_tables_alone():
    env = parallel_env(n_agents=4, obstacle_density=0.1)
    agent = make_layered(env, seed=0, shared_table=False)
    obs, _ = env.reset(seed=0)
    x = np.stack(list(obs.values()))
    q0 = agent.qtable.q.copy()
    acts = agent.act_arrays(x)
    assert acts.shape == (4,) and acts.dtype == np.int64
    terms, flags = np.zeros((4, 4)), np.zeros(4, bool)
    bad = [
        (lambda: agent.act_arrays(x[:, :-1]), r"observations must be an \(n, \d+\) array"),
        (lambda: agent.act_arrays(np.where(np.arange(x.shape[1]) == 3, np.nan, x)), "NaN or inf"),
        (lambda: agent.act_arrays(x, np.array([0, 1, 2, 9])), "robots must lie in"),
        (lambda: agent.act_arrays(x, np.array([0, 1, 1, 2])), "robots must be distinct"),
        (lambda: agent.act_arrays(np.vstack([x, x])), "pass robots"),
        (lambda: agent.learn_arrays(x, acts + 10, terms, x, flags, flags), "actions must lie in"),
        (lambda: agent.learn_arrays(x, acts.astype(float), terms, x, flags, flags), "actions must be 4 ints"),
        (lambda: agent.learn_arrays(x, acts, terms[:, :3], x, flags, flags), "reward_terms must have shape"),
        (lambda: agent.learn_arrays(x, acts, terms, x[:3], flags, flags), "next_observations must have 4 rows"),
        (lambda: agent.learn_arrays(x, acts, terms, x, flags.astype(int), flags), "terminated must be a bool"),
    ]
    for call, message in bad:
        with pytest.raises(ValueError, match=message):
            call()
    assert np.array_equal(agent.qtable.q, q0)
    shared = make_layered(env, seed=0)
    assert shared.act_arrays(np.vstack([x, x]), np.array([0, 1, 2, 3, 0, 1, 2, 3])).shape == (8,)
    assert agent.act_arrays(x[:0]).shape == (0,)
