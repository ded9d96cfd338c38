"""The compiled kernels equal the numpy formulation they replace, number for number."""

import numpy as np
import pytest

import swarmpqa
from swarmpqa.learning import _select_kernels as SEL
from swarmpqa.learning.agent import make_layered
from swarmpqa.learning.compiled import generator_handle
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


NO_GEN = np.zeros(2, np.intp)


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


_KEEP = []  # the generators whose handles the kernels use (a handle is valid while its generator lives)


def _gen(seed):
    """A generator, its kernel handle, and a twin that yields the uniforms the kernels will draw."""
    g = np.random.default_rng(seed)
    _KEEP.append(g)
    return g, generator_handle(g), np.random.default_rng(seed)


def _choose(mode, states, allowed, q_rows, n_rows, priors, stochastic, sel, gen_b=NO_GEN, experienced=True,
            prior_tie=None, p=None, gen_c=NO_GEN, eps_c=0.0, cq=None, applicable=None):
    n, nb = len(states), allowed.shape[1]
    cq = (np.zeros((0, 1)), np.zeros((0, 1), np.int32), np.zeros((0, 1))) if cq is None else cq
    return SEL.choose(mode, np.zeros((0, 1)) if p is None else p, gen_c, eps_c,
                      np.ones((n, nb), bool) if applicable is None else applicable, np.arange(nb), np.arange(nb),
                      cq[0], cq[1], len(cq[0]), np.zeros(n, np.int64), states, cq[2], stochastic, q_rows, n_rows,
                      np.zeros(n, np.int64), allowed, sel._qs, sel._ps, sel.uses_prior, priors, gen_b, experienced,
                      np.zeros(nb, bool) if prior_tie is None else prior_tie)


def _select(mode, states, allowed, q_rows, n_rows, priors, stochastic, sel, gen_b, experienced=True, prior_tie=None,
            gen_c=NO_GEN, eps_c=0.0, cq=None, applicable=None, c_scales=(0.0, 0.0)):
    n, nb = len(states), allowed.shape[1]
    cq = (np.zeros((0, 1)), np.zeros((0, 1), np.int32), np.zeros((0, 1))) if cq is None else cq
    return SEL.select(mode, gen_c, eps_c, c_scales[0], c_scales[1],
                      np.ones((n, nb), bool) if applicable is None else applicable, np.arange(nb), np.arange(nb),
                      cq[0], cq[1], len(cq[0]), np.zeros(n, np.int64), states, cq[2], stochastic, q_rows, n_rows,
                      np.zeros(n, np.int64), allowed, sel._qs, sel._ps, sel.uses_prior, priors, sel._eps, sel._floor,
                      gen_b, experienced, np.zeros(nb, bool) if prior_tie is None else prior_tie)


@pytest.mark.parametrize("names", [("pqa", "boltzmann", "boltzmann"), ("random", "epsilon_greedy", "boltzmann"),
                                   ("pqa", "pqa", "greedy"), ("epsilon_greedy", "epsilon_greedy", "epsilon_greedy")])
def test_compiled_behaviour_draws_equal_the_mixed_selector(names):
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(1)
    sel = MixedSelector([make_strategy(s, 0, epsilon=0.2) for s in names])
    n = len(which)
    rows = states[np.arange(n), which]
    ref = sel.weights(which, q_rows[rows], priors[states[np.arange(n), which + 4]], allowed[np.arange(n), which])
    g, handle, twin = _gen(7)
    want = sample(ref, twin.random(n))
    behaviour, z, _ = _choose(SEL.FIXED, states, allowed, q_rows, n_rows, priors, True, sel)
    p = np.exp(z, out=z)
    acts = SEL.sample_actions(p, behaviour, allowed, sel._eps, sel._floor, handle)
    assert np.array_equal(behaviour, which)
    assert np.array_equal(p, np.add.accumulate(ref, axis=1))  # the kernel leaves the CDF behind
    assert np.array_equal(acts, want)
    assert g.random() == twin.random()  # the generator moved on as Generator.random moves it
    _, handle, twin = _gen(8)
    fused_behaviour, fused = _select(SEL.FIXED, states, allowed, q_rows, n_rows, priors, True, sel, handle)
    assert np.array_equal(fused_behaviour, which) and np.array_equal(fused, sample(ref, twin.random(n)))


@pytest.mark.parametrize("experienced, fallback", [(True, False), (True, True), (False, False), (False, True)])
def test_compiled_greedy_choice_equals_greedy_choice(experienced, fallback):
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(2)
    sel = MixedSelector([make_strategy(s, 0) for s in ("pqa", "boltzmann", "pqa")])
    n = len(which)
    rows, pr = states[np.arange(n), which], states[np.arange(n), which + 4]
    mask = allowed[np.arange(n), which]
    seen = n_rows[rows] > 0 if experienced else None
    tie = np.array([True, False, True]) & fallback
    for kernel in (_choose, _select):
        _, handle, twin = _gen(3)
        ref = greedy_choice(q_rows[rows], mask, twin.random(n), seen)
        if fallback:
            ref = np.where(tie[which], greedy_choice(q_rows[rows], mask, None, seen, priors[pr]), ref)
        acts = kernel(SEL.FIXED, states, allowed, q_rows, n_rows, priors, False, sel, handle, experienced, tie)[-1]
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
    ref = weights(cq[s], prior_table[s], np.log(1000.0), 1.0, eps, 0.0, applicable)
    coord = dict(eps_c=eps, cq=(cq, cn, prior_table), applicable=applicable)
    z = SEL.coordinator_logits(cq, 36, np.zeros(n, np.int64), states, nb, prior_table, True, 1.0, np.log(1000.0),
                               applicable)
    _, handle, twin = _gen(4)
    got = _choose(SEL.SAMPLED, states, allowed, q_rows, n_rows, priors, True, sel, p=np.exp(z), gen_c=handle,
                  **coord)[0]
    assert np.array_equal(got, sample(ref, twin.random(n)))
    _, handle, twin = _gen(5)
    _, b_handle, _ = _gen(6)
    got = _select(SEL.SAMPLED, states, allowed, q_rows, n_rows, priors, True, sel, b_handle, gen_c=handle,
                  c_scales=(np.log(1000.0), 1.0), **coord)[0]
    assert np.array_equal(got, sample(ref, twin.random(n)))
    want = greedy_choice(cq[s], applicable, None, cn[s] > 0, prior_table[s])
    assert np.array_equal(_choose(SEL.GREEDY, states, allowed, q_rows, n_rows, priors, True, sel, **coord)[0], want)


def test_one_exp_for_a_small_batch_draws_what_the_split_calls_draw():
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(4, n=16)
    n, nb = len(which), 3
    cq, prior_table = rng.normal(size=(36, nb)), np.where(rng.random((36, nb)) < 0.3, 2.0, 0.0)
    states[:, nb] = rng.integers(0, 36, n)
    applicable = np.ones((n, nb), bool)
    sel = MixedSelector([make_strategy(s, 0, epsilon=0.1) for s in ("pqa", "epsilon_greedy", "boltzmann")])
    z = SEL.all_logits(cq, 36, np.zeros(n, np.int64), states, prior_table, 1.0, np.log(1000.0), applicable, q_rows,
                       np.zeros(n, np.int64), allowed, sel._qs, sel._ps, sel.uses_prior, priors)
    _, hc, twin_c = _gen(1)
    _, hb, twin_b = _gen(2)
    behaviour, acts = SEL.choose_and_sample(np.exp(z, out=z), hc, 0.0, applicable, allowed, sel._eps, sel._floor, hb)
    s = states[:, nb]
    want_b = sample(weights(cq[s], prior_table[s], np.log(1000.0), 1.0, 0.0, 0.0, applicable), twin_c.random(n))
    rows = states[np.arange(n), want_b]
    ref = sel.weights(want_b, q_rows[rows], priors[states[np.arange(n), want_b + 4]],
                      allowed[np.arange(n), want_b])
    assert np.array_equal(behaviour, want_b) and np.array_equal(acts, sample(ref, twin_b.random(n)))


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
