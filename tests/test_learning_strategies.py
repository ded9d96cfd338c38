"""Selection strategies: normalised, never-zero probabilities; eq. 4; the PQA weighting; seeded draws."""

import math

import numpy as np
import pytest

from swarmpqa.config import SwarmConfig
from swarmpqa.learning.priors import pqa_logits
from swarmpqa.learning.strategies import (
    BoltzmannStrategy,
    GreedyStrategy,
    MixedSelector,
    PQAStrategy,
    make_strategy,
    sample,
)

TURNS = np.asarray(SwarmConfig().robot.turn_angles)
NAMES = ("random", "boltzmann", "pqa", "epsilon_greedy", "greedy")


def _q(n=64, seed=0):
    return np.random.default_rng(seed).normal(0, 3, size=(n, 6))


def _prior(n=64, seed=0):
    rng = np.random.default_rng(seed)
    return pqa_logits(rng.uniform(-math.pi, math.pi, n), rng.random(n) < 0.2, TURNS, 0.5)


@pytest.mark.parametrize("name", NAMES)
def test_probabilities_are_normalised(name):
    s = make_strategy(name, 0, k=10.0)
    p = s.probabilities(_q(), _prior() if s.uses_prior else None)
    assert p.shape == (64, 6)
    assert np.allclose(p.sum(axis=1), 1.0)


@pytest.mark.parametrize("name", ["random", "boltzmann", "pqa", "epsilon_greedy"])
def test_learning_strategies_never_give_zero(name):
    s = make_strategy(name, 0, k=1000.0, min_prob=1e-6)
    q = _q() * 10  # large differences: k**Q underflows without the floor
    p = s.probabilities(q, _prior())
    assert (p > 0).all()
    assert p.min() >= 1e-6 / (1 + 6e-6) - 1e-15


def test_random_is_uniform_whatever_q():
    p = make_strategy("random", 0).probabilities(_q())
    assert np.allclose(p, 1 / 6)


def test_boltzmann_is_eq4():
    k = 10.0
    q = _q(8)
    p = BoltzmannStrategy(k, 0).probabilities(q)
    want = k ** q / (k ** q).sum(axis=1, keepdims=True)
    assert np.allclose(p, want, rtol=1e-5, atol=1e-5)


def test_pqa_weights_k_pow_q_by_rank():
    k, decay = 10.0, 0.5
    q = np.random.default_rng(1).normal(0, 0.5, size=(5, 6))
    alpha = np.radians([100.0, 130.0, 220.0, 250.0, 260.0])  # cases 3 and 4: ranked, no forced action
    prior = pqa_logits(alpha, np.zeros(5, bool), TURNS, decay)
    p = PQAStrategy(k, 0).probabilities(q, prior)
    w = k ** q * np.exp(prior)
    assert np.allclose(p, w / w.sum(axis=1, keepdims=True), atol=1e-6)
    # with equal Q the best-ranked action is the most likely, each rank down halves the probability
    flat = PQAStrategy(k, 0).probabilities(np.zeros((1, 6)), prior[:1])[0]
    order = np.argsort(-flat)
    assert np.allclose(flat[order][1:] / flat[order][:-1], decay)


def test_pqa_forced_cases_select_the_forced_action_but_keep_others_possible():
    prior = pqa_logits(np.array([0.0, math.pi]), np.array([True, False]), TURNS, 0.5)
    p = PQAStrategy(10.0, 0).probabilities(np.zeros((2, 6)), prior)
    assert p[0, 0] > 0.9999 and p[1, 5] > 0.9999
    assert (p > 0).all()


def test_pqa_needs_a_prior():
    with pytest.raises(ValueError, match="prior"):
        PQAStrategy(10.0, 0).probabilities(np.zeros((1, 6)))


def test_epsilon_greedy_mass():
    q = np.zeros((1, 6))
    q[0, 2] = 1.0
    p = make_strategy("epsilon_greedy", 0, epsilon=0.3).probabilities(q)[0]
    assert p[2] == pytest.approx(0.7 + 0.3 / 6, abs=1e-6)
    assert np.allclose(np.delete(p, 2), 0.3 / 6, atol=1e-6)


def test_greedy_is_argmax_and_breaks_ties_by_prior():
    q = _q(32)
    a = GreedyStrategy(0).select(q)
    assert (a == q.argmax(axis=1)).all()
    prior = pqa_logits(np.radians(np.full(4, 120.0)), np.zeros(4, bool), TURNS, 0.5)
    tied = GreedyStrategy(0, tie_prior=True).select(np.zeros((4, 6)), prior)
    assert (tied == 4).all()  # +40 ranks first for a repulsion at 120 degrees
    assert make_strategy("pqa", 0, k=10.0).greedy().tie_prior
    assert not make_strategy("boltzmann", 0, k=10.0).greedy().tie_prior


def test_sampling_follows_the_probabilities():
    s = BoltzmannStrategy(3.0, np.random.default_rng(5))
    q = np.tile(np.array([[0.0, 1.0, 2.0, 0.5, -1.0, 0.0]]), (20000, 1))
    a = s.select(q)
    freq = np.bincount(a, minlength=6) / len(a)
    assert np.allclose(freq, s.probabilities(q[:1])[0], atol=0.012)


def test_sample_is_inverse_cdf():
    p = np.array([[0.2, 0.3, 0.5]] * 3)
    assert sample(p, np.array([0.0, 0.25, 0.99])).tolist() == [0, 1, 2]


def test_seeded_strategies_repeat_exactly():
    q, prior = _q(), _prior()
    a1 = make_strategy("pqa", 7, k=10.0).select(q, prior)
    a2 = make_strategy("pqa", 7, k=10.0).select(q, prior)
    assert (a1 == a2).all()


def test_mixed_selector_matches_each_strategy_on_its_rows():
    strategies = [make_strategy("pqa", 1, k=10.0), make_strategy("random", 2), make_strategy("boltzmann", 3)]
    sel = MixedSelector(strategies)
    which = np.array([0, 1, 2, 0, 2, 1])
    q, prior = _q(6), _prior(6)
    p = sel.probabilities(which, q, prior)
    for i, w in enumerate(which):
        s = strategies[w]
        want = s.probabilities(q[i:i + 1], prior[i:i + 1])
        assert np.allclose(p[i], want[0])


@pytest.mark.parametrize("bad", [dict(name="softmax"), dict(name="boltzmann", k=1.0), dict(name="epsilon_greedy",
                                                                                         epsilon=2.0)])
def test_bad_parameters_raise(bad):
    with pytest.raises(ValueError):
        make_strategy(bad.pop("name"), 0, **bad)
