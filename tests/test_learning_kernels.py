"""The compiled kernels equal the numpy formulation they replace, number for number."""

import numpy as np
import pytest

import swarmpqa
from swarmpqa.learning import _step_kernels as SK
from swarmpqa.learning.agent import make_layered
from swarmpqa.learning.features import stack_observations
from swarmpqa.learning.qtable import QTable
from swarmpqa.learning.strategies import MixedSelector, greedy_choice, make_strategy, sample, weights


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


def _selection_case(seed, n=3000, nb=3, na=6):
    """Random Q rows, priors, states and allowed sets for the selection kernels (robot i drives behaviour
    ``states[i, nb]`` through an identity fixed-priority table)."""
    rng = np.random.default_rng(seed)
    q_rows = rng.normal(size=(300, na)) * 3
    q_rows[rng.random(q_rows.shape) < 0.2] = 0.0  # exact ties
    n_rows = (rng.random((300, na)) < 0.6).astype(np.int32)
    n_rows[:20] = 0  # states with nothing experienced
    priors = rng.normal(size=(40, na))
    priors[:, 2] = priors[:, 1]  # tied priors
    which = rng.integers(0, nb, n)
    states = np.zeros((n, 2 * nb + 1), np.int64)
    states[:, :nb] = rng.integers(0, 300, (n, nb))
    states[:, nb] = which
    states[:, nb + 1:] = rng.integers(0, 40, (n, nb))
    allowed = rng.random((n, nb, na)) < 0.6
    allowed[np.arange(n), :, rng.integers(0, na, n)] = True
    return rng, q_rows, n_rows, priors, which, states, allowed


def _choose(mode, which, states, allowed, q_rows, n_rows, priors, stochastic, sel, u_b=None, experienced=True,
            prior_tie=None, p=None, u_c=None, eps_c=0.0, cq=None, applicable=None):
    n, nb = len(which), allowed.shape[1]
    none_f, none_r = np.zeros(0), np.zeros((0, 1))
    cq = (none_r, np.zeros((0, 1), np.int32), none_r) if cq is None else cq
    return SK.choose(mode, none_r if p is None else p, none_f if u_c is None else u_c, eps_c,
                     np.ones((n, nb), bool) if applicable is None else applicable, np.arange(nb),
                     np.arange(nb), cq[0], cq[1], len(cq[0]), np.zeros(n, np.int64), states, nb,
                     cq[2], stochastic, q_rows, n_rows, np.zeros(n, np.int64), allowed,
                     sel._qs, sel._ps, sel.uses_prior, priors, none_f if u_b is None else u_b, experienced,
                     np.zeros(nb, bool) if prior_tie is None else prior_tie)


@pytest.mark.parametrize("names", [("pqa", "boltzmann", "boltzmann"), ("random", "epsilon_greedy", "boltzmann"),
                                   ("pqa", "pqa", "greedy"), ("epsilon_greedy", "epsilon_greedy", "epsilon_greedy")])
def test_compiled_behaviour_draw_equals_the_mixed_selector(names):
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(1)
    g = np.random.default_rng(0)
    sel = MixedSelector([make_strategy(s, g, epsilon=0.2) for s in names])
    n = len(which)
    rows = states[np.arange(n), which]
    mask = allowed[np.arange(n), which]
    ref = sel.weights(which, q_rows[rows], priors[states[np.arange(n), which + 4]], mask)
    u = rng.random(n)
    behaviour, z, _ = _choose(SK.FIXED, which, states, allowed, q_rows, n_rows, priors, True, sel)
    p = np.exp(z, out=z)
    acts = SK.sample_actions(p, behaviour, allowed, sel._eps, sel._floor, u)
    assert np.array_equal(behaviour, which)
    assert np.array_equal(p, np.add.accumulate(ref, axis=1))  # the kernel leaves the CDF behind
    assert np.array_equal(acts, sample(ref, u))


@pytest.mark.parametrize("experienced, fallback", [(True, False), (True, True), (False, False), (False, True)])
def test_compiled_greedy_choice_equals_greedy_choice(experienced, fallback):
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(2)
    sel = MixedSelector([make_strategy(s, 0) for s in ("pqa", "boltzmann", "pqa")])
    n = len(which)
    rows, pr = states[np.arange(n), which], states[np.arange(n), which + 4]
    mask, u = allowed[np.arange(n), which], rng.random(n)
    seen = n_rows[rows] > 0 if experienced else None
    ref = greedy_choice(q_rows[rows], mask, u, seen)
    tie = np.array([True, False, True]) & fallback
    if fallback:
        ref = np.where(tie[which], greedy_choice(q_rows[rows], mask, None, seen, priors[pr]), ref)
    _, _, acts = _choose(SK.FIXED, which, states, allowed, q_rows, n_rows, priors, False, sel, u, experienced, tie)
    assert np.array_equal(acts, ref)


@pytest.mark.parametrize("eps", [0.0, 0.15])
def test_compiled_coordinator_choice_equals_weights_and_sample(eps):
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(3)
    n, nb = len(which), 3
    cq, cn = rng.normal(size=(36, nb)) * 2, (rng.random((36, nb)) < 0.5).astype(np.int32)
    prior_table = np.zeros((36, nb))
    prior_table[np.arange(36), rng.integers(0, nb, 36)] = 2.0
    states[:, nb] = rng.integers(0, 36, n)
    applicable = rng.random((n, nb)) < 0.7
    applicable[np.arange(n), rng.integers(0, nb, n)] = True
    sel = MixedSelector([make_strategy(s, 0) for s in ("pqa", "boltzmann", "boltzmann")])
    s = states[:, nb]
    z = SK.coordinator_logits(cq, 36, np.zeros(n, np.int64), states, nb, prior_table, True, 1.0, np.log(1000.0),
                              applicable)
    ref = weights(cq[s], prior_table[s], np.log(1000.0), 1.0, eps, 0.0, applicable)
    u = rng.random(n)
    got, _, _ = _choose(SK.SAMPLED, which, states, allowed, q_rows, n_rows, priors, True, sel, p=np.exp(z), u_c=u,
                        eps_c=eps, cq=(cq, cn, prior_table), applicable=applicable)
    assert np.array_equal(got, sample(ref, u))
    greedy, _, _ = _choose(SK.GREEDY, which, states, allowed, q_rows, n_rows, priors, True, sel,
                           cq=(cq, cn, prior_table), applicable=applicable)
    assert np.array_equal(greedy, greedy_choice(cq[s], applicable, None, cn[s] > 0, prior_table[s]))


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
