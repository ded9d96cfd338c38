"""The compiled hot path equals the numpy formulation it replaces, number for number."""

import numpy as np
import pytest

import swarmpqa
from swarmpqa.learning import _kernels as K
from swarmpqa.learning.agent import make_layered
from swarmpqa.learning.features import stack_observations
from swarmpqa.learning.qtable import QTable
from swarmpqa.learning.strategies import sample, weights


@pytest.mark.parametrize("strategy", ["pqa", "pqa_all"])
def test_features_and_states_equal_the_numpy_reference_on_env_observations(strategy):
    env = swarmpqa.parallel_env(n_agents=16, obstacle_density=0.2)
    agent = make_layered(env, seed=0, strategy=strategy)
    ex = agent.extractor
    obs, infos = env.reset(seed=0)
    rows = []
    for _ in range(40):
        actions = agent.act(obs, infos)
        if not actions:
            break
        rows.append(stack_observations(obs, list(obs), ex.g.layout.size))
        obs, _, _, _, infos = env.step(actions)
    x = np.vstack(rows)
    sym = x[:64].copy()  # left-right symmetric readings: F has an exact zero component
    r = ex.g.layout.n_rays
    half = np.random.default_rng(0).choice([0.1, 0.3, 1.0], size=(64, r // 2 + 1))
    sym[:, ex._ranges] = np.concatenate([half, half[:, -2::-1]], axis=1)[:, :r]
    x = np.vstack([x, sym])
    fast, ref = ex(x), ex.reference(x)
    assert np.array_equal(fast.values, ref.values)
    assert np.array_equal(fast.static_alpha, ref.static_alpha)
    assert np.array_equal(fast.static_clear, ref.static_clear)
    if ref.dynamic_alpha is not None:
        assert np.array_equal(fast.dynamic_alpha, ref.dynamic_alpha)
        assert np.array_equal(fast.dynamic_clear, ref.dynamic_clear)
    assert np.array_equal(agent.encoder(fast), agent.encoder.reference(ref))


@pytest.mark.parametrize("eps, masked", [(0.0, True), (0.1, True), (0.1, False), (0.0, False)])
def test_compiled_selection_draws_what_weights_and_sample_draw(eps, masked):
    rng = np.random.default_rng(1)
    n, a = 4000, 6
    q = rng.normal(size=(300, a)) * 3
    rows, which = rng.integers(0, 300, n), rng.integers(0, 3, n)
    qs, e, floor = np.array([np.log(10), 0.0, 1e9]), np.array([0.0, eps, 0.0]), np.array([1e-6, 1e-6, 0.0])
    prior, prow = rng.normal(size=(40, a)), rng.integers(0, 40, n)
    mask = np.ones((3, a), bool)
    mask[2, [2, 5]] = False
    u = rng.random(n)
    z = K.logits(q, rows, which, qs, prior, prow, True, mask, masked)
    np.exp(z, out=z)
    ref = weights(q[rows], prior[prow], qs[which], 1.0, e[which], floor[which], mask[which] if masked else None)
    got = K.sample_weights(z, which, e, floor, mask, masked, u)
    assert np.array_equal(z, np.add.accumulate(ref, axis=1))  # the kernel leaves the CDF behind
    assert np.array_equal(got, sample(ref, u))


@pytest.mark.parametrize("unique, lr", [(True, None), (False, None), (True, 0.3)])
def test_compiled_update_equals_targets_then_apply(unique, lr):
    rng = np.random.default_rng(2)
    fast, ref = (QTable(2, 5, 3, 0.9, lr) for _ in range(2))
    mask = rng.random((5, 3)) < 0.7
    mask[:, 0] = True
    for _ in range(30):
        m = 6
        tables = np.arange(m) % 2 if unique else rng.integers(0, 2, m)
        states = rng.permutation(10)[:m] % 5 if not unique else np.array([0, 0, 1, 1, 2, 2])[rng.permutation(m)]
        acts = rng.integers(0, 3, m) if not unique else np.arange(m) % 3
        nxt, rew, term = rng.integers(0, 5, m), rng.normal(size=m), rng.random(m) < 0.2
        if unique:  # one robot per (table, state, action)
            keys = set()
            keep = [i for i in range(m) if (t := (tables[i], states[i], acts[i])) not in keys and not keys.add(t)]
            tables, states, acts, nxt, rew, term = (v[keep] for v in (tables, states, acts, nxt, rew, term))
        fast.update(tables, states, acts, rew, nxt, term, unique=unique, valid_next=mask[nxt])
        flat = ref.rows(tables, states) * 3 + acts
        ref.apply(flat, ref.targets(rew, ref.rows(tables, nxt), term, mask[nxt]), unique)
    assert np.array_equal(fast.q, ref.q) and np.array_equal(fast.n, ref.n)
