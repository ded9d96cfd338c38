"""The compiled kernels equal the numpy formulation they replace, number for number."""

import numpy as np
import pytest
from _flights import flown_observations, symmetric_readings
from _libm_probe import libm_matches_numpy

import swarmpqa
from swarmpqa.learning import _select_kernels as SEL
from swarmpqa.learning.agent import make_layered
from swarmpqa.learning.compiled import generator_handle
from swarmpqa.learning.qtable import QTable
from swarmpqa.learning.strategies import MixedSelector, greedy_choice, make_strategy, sample, weights


@pytest.mark.parametrize("strategy", ["pqa", "pqa_all"])
def test_features_and_states_equal_the_numpy_reference_on_env_observations(strategy):
    env = swarmpqa.parallel_env(n_agents=16, obstacle_density=0.2)
    agent = make_layered(env, seed=0, strategy=strategy)
    ex = agent.extractor
    x = flown_observations(env, agent)
    sym = symmetric_readings(x, ex)  # left-right symmetric readings: F has an exact zero component
    x = np.vstack([x, sym])
    fast, ref = ex(x), ex.reference(x)
    assert np.array_equal(fast.values, ref.values)
    assert np.array_equal(fast.static_alpha, ref.static_alpha)
    assert np.array_equal(fast.static_clear, ref.static_clear)
    if ref.dynamic_alpha is not None:
        assert np.array_equal(fast.dynamic_alpha, ref.dynamic_alpha)
        assert np.array_equal(fast.dynamic_clear, ref.dynamic_clear)
    assert np.array_equal(agent.encoder(fast), agent.encoder.reference(ref))


NO_GEN = np.zeros((0, 2), np.intp)
NUMPY_IS_LIBM = pytest.mark.skipif(not libm_matches_numpy(), reason="numba vectorises with SVML on this machine: "
                                   "the numpy references round differently from the kernels there")


def _selection_case(seed, n=3000, nb=3, na=6):
    """Random Q rows, priors, states and allowed sets for the selection kernels (robot i drives behaviour
    ``states[i, nb]`` through an identity fixed-priority table)."""
    rng = np.random.default_rng(seed)
    q_rows = rng.normal(size=(300, na)) * 3
    q_rows[rng.random(q_rows.shape) < 0.2] = 0.0  # exact ties
    n_rows = (rng.random((300, na)) < 0.6).astype(np.int32) * rng.integers(1, 5, (300, na)).astype(np.int32)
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
    """A generator, its ``(1, 2)`` kernel handle, and a twin that yields the uniforms the kernels will draw."""
    g = np.random.default_rng(seed)
    _KEEP.append(g)
    return g, generator_handle(g)[None], np.random.default_rng(seed)


def _select(mode, states, allowed, q_rows, n_rows, priors, stochastic, sel, gen_b, experienced=True, prior_tie=None,
            gen_c=NO_GEN, eps_c=0.0, cq=None, applicable=None, c_scales=(0.0, 0.0), fade=0.0, group=None):
    n, nb = len(states), allowed.shape[1]
    cq = (np.zeros((0, 1)), np.zeros((0, 1), np.int32), np.zeros((0, 1))) if cq is None else cq
    coord = SEL.Coordination(mode, eps_c, c_scales[0], c_scales[1], np.arange(nb), np.arange(nb), cq[2], len(cq[0]),
                             nb - 1, -1)
    selection = SEL.Selection(sel._qs, sel._ps, sel._eps, sel._floor, sel.uses_prior, fade, priors,
                              np.zeros(nb, bool) if prior_tie is None else prior_tie, experienced)
    applicable = np.ones((n, nb), bool) if applicable is None else applicable
    return SEL.select(coord, selection, stochastic, (q_rows, n_rows, cq[0], cq[1]),
                      (np.zeros(n, np.int64), np.zeros(n, np.int64), states, allowed, applicable),
                      (gen_c, gen_b, np.zeros(n, np.int64) if group is None else group))


@NUMPY_IS_LIBM
@pytest.mark.parametrize("fade", [0.0, 1.0, 4.0])
@pytest.mark.parametrize("names", [("pqa", "boltzmann", "boltzmann"), ("random", "epsilon_greedy", "boltzmann"),
                                   ("pqa", "pqa", "greedy"), ("epsilon_greedy", "epsilon_greedy", "epsilon_greedy")])
def test_compiled_behaviour_draws_equal_the_mixed_selector(names, fade):
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(1)
    sel = MixedSelector([make_strategy(s, 0, epsilon=0.2) for s in names])
    n = len(which)
    rows = states[np.arange(n), which]
    prior = priors[states[np.arange(n), which + 4]]
    if fade and sel.uses_prior:  # BehaviourLayer.select's fading prior
        prior = prior * (fade / (fade + n_rows[rows].sum(axis=1)))[:, None]
    ref = sel.weights(which, q_rows[rows], prior, allowed[np.arange(n), which])
    g, handle, twin = _gen(8)
    behaviour, acts = _select(SEL.FIXED, states, allowed, q_rows, n_rows, priors, True, sel, handle, fade=fade)
    assert np.array_equal(behaviour, which) and np.array_equal(acts, sample(ref, twin.random(n)))
    assert g.random() == twin.random()  # the generator moved on as Generator.random moves it


@NUMPY_IS_LIBM
@pytest.mark.parametrize("experienced, fallback", [(True, False), (True, True), (False, False), (False, True)])
def test_compiled_greedy_choice_equals_greedy_choice(experienced, fallback):
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(2)
    sel = MixedSelector([make_strategy(s, 0) for s in ("pqa", "boltzmann", "pqa")])
    n = len(which)
    rows, pr = states[np.arange(n), which], states[np.arange(n), which + 4]
    mask = allowed[np.arange(n), which]
    seen = n_rows[rows] > 0 if experienced else None
    tie = np.array([True, False, True]) & fallback
    _, handle, twin = _gen(3)
    ref = greedy_choice(q_rows[rows], mask, twin.random(n), seen)
    if fallback:
        ref = np.where(tie[which], greedy_choice(q_rows[rows], mask, None, seen, priors[pr]), ref)
    acts = _select(SEL.FIXED, states, allowed, q_rows, n_rows, priors, False, sel, handle, experienced, tie)[-1]
    assert np.array_equal(acts, ref)


@NUMPY_IS_LIBM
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
    _, handle, twin = _gen(5)
    _, b_handle, _ = _gen(6)
    got = _select(SEL.SAMPLED, states, allowed, q_rows, n_rows, priors, True, sel, b_handle, gen_c=handle,
                  c_scales=(np.log(1000.0), 1.0), **coord)[0]
    assert np.array_equal(got, sample(ref, twin.random(n)))
    want = greedy_choice(cq[s], applicable, None, cn[s] > 0, prior_table[s])
    _, b_handle, _ = _gen(7)
    assert np.array_equal(_select(SEL.GREEDY, states, allowed, q_rows, n_rows, priors, True, sel, b_handle,
                                  **coord)[0], want)


@pytest.mark.parametrize("stochastic", [True, False])
def test_rows_of_several_learners_draw_what_each_learner_draws_alone(stochastic):
    """A batch of rows from three groups (learners), interleaved, with a learned coordinator: each group's
    behaviours and actions are those of a call with its rows alone, and each generator moves on as there.
    Only group 1 has rows driven by the epsilon-greedy behaviour, so the epsilon mix applies to its rows only."""
    rng, q_rows, n_rows, priors, which, states, allowed = _selection_case(4, n=600)
    n, nb = len(which), 3
    cq, cn = rng.normal(size=(3 * 36, nb)), (rng.random((3 * 36, nb)) < 0.5).astype(np.int32)
    prior_table = np.where(rng.random((36, nb)) < 0.3, 2.0, 0.0)
    states[:, nb] = rng.integers(0, 36, n)
    group = rng.integers(0, 3, n)
    sel = MixedSelector([make_strategy(s, 0, epsilon=0.3) for s in ("pqa", "epsilon_greedy", "boltzmann")])
    applicable = np.ones((n, nb), bool)
    applicable[group != 1, 1] = False  # epsilon-greedy drives in group 1 only
    seeds = [11, 12, 13]
    gens = [_gen(s) for s in seeds] + [_gen(s + 100) for s in seeds]
    gens_c = np.vstack([g[1] for g in gens[3:]])
    gens_b = np.vstack([g[1] for g in gens[:3]])
    coord = SEL.Coordination(SEL.SAMPLED, 0.0, np.log(1000.0), 1.0, np.arange(nb), np.arange(nb), prior_table, 36,
                             nb - 1, -1)
    selection = SEL.Selection(sel._qs, sel._ps, sel._eps, sel._floor, sel.uses_prior, 1.0, priors, np.zeros(nb, bool),
                              True)
    tables = group.astype(np.int64)
    base = np.zeros(n, np.int64)
    together = SEL.select(coord, selection, stochastic, (q_rows, n_rows, cq, cn),
                          (tables, base, states, allowed, applicable), (gens_c, gens_b, group))
    for g in range(3):
        rows = np.flatnonzero(group == g)
        twin_c = generator_handle(gens[3 + g][2])[None]
        twin_b = generator_handle(gens[g][2])[None]
        alone = SEL.select(coord, selection, stochastic, (q_rows, n_rows, cq, cn),
                           (tables[rows], base[rows], states[rows], allowed[rows], applicable[rows]),
                           (twin_c, twin_b, np.zeros(len(rows), np.int64)))
        assert np.array_equal(together[0][rows], alone[0]) and np.array_equal(together[1][rows], alone[1])
        assert gens[g][0].random() == gens[g][2].random() and gens[3 + g][0].random() == gens[3 + g][2].random()


@pytest.mark.parametrize("unique, lr", [(True, None), (False, None), (True, 0.3), (False, 0.3)])
def test_compiled_update_equals_targets_then_apply(unique, lr):
    """The kernel's update is ``QTable.apply`` of ``QTable.targets`` (the numpy formulation), duplicates
    included: a constant rate on a shared table moves an entry hit k times 1 - (1 - lr)^k towards the
    mean of its targets (libm's ``pow`` in the kernel; numpy's own ``power`` may round the last bit
    otherwise on AVX-512 machines, hence the tolerance there)."""
    rng = np.random.default_rng(2)
    fast, ref = (QTable(2, 5, 3, 0.9, lr) for _ in range(2))
    mask = rng.random((5, 3)) < 0.7
    mask[:, 0] = True
    repeated = False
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
        repeated = repeated or len(set(flat.tolist())) < len(flat)
        ref.apply(flat, ref.targets(rew, ref.rows(tables, nxt), term, mask[nxt]), unique)
    assert np.array_equal(fast.n, ref.n)
    assert unique or repeated  # the batches hit some entries more than once
    if lr is not None and not unique:
        np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-12)
    else:
        assert np.array_equal(fast.q, ref.q)


def test_static_repulsion_rounds_as_numpys_blas_product():
    """F = w @ away formed in the kernel equals numpy's BLAS product bit for bit, over several rows (fused
    multiply-adds over the rays) and over one row (pairs of plain products), symmetric readings (exact
    zeros) and other ray counts included."""
    from swarmpqa.learning import _context_kernels as CK

    rng = np.random.default_rng(3)
    for trial in range(400):
        r = int(rng.choice([3, 5, 7, 9, 11]))
        ang = np.linspace(-np.pi / 2, np.pi / 2, r)
        away = -np.stack([np.cos(ang), np.sin(ang)], axis=1)
        m = int(rng.integers(2, 70))
        w = rng.exponential(size=(m, r)) * (rng.random((m, r)) < 0.6)
        if trial % 2:
            w[: m // 2] = np.concatenate([w[: m // 2, : r // 2 + 1], w[: m // 2, r // 2 - 1::-1]], axis=1)[:, :r]
        got = CK.static_repulsion(w, away, np.zeros(m, bool), np.empty((m, 2)))
        assert np.array_equal(got.view(np.int64), (w @ away).view(np.int64))
        one = CK.static_repulsion(w[:1], away, np.ones(1, bool), np.empty((1, 2)))
        assert np.array_equal(one.view(np.int64), (w[:1] @ away).view(np.int64))
