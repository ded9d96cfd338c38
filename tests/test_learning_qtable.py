"""The tabular Q update: eq. 5 with the visit-count rate of eq. 6, terminal handling, batched duplicates."""

import numpy as np
import pytest

from swarmpqa.learning.qtable import QTable


def _one(q: QTable, s, a, r, s2, terminal, table=0):
    q.update(np.array([table]), np.array([s]), np.array([a]), np.array([r], float), np.array([s2]),
             np.array([terminal]))


def test_tables_start_at_zero():
    q = QTable(3, 5, 6)
    assert q.q.shape == (3, 5, 6) and not q.q.any() and not q.n.any()


def test_visit_count_schedule_first_update_uses_one_half():
    q = QTable(1, 2, 2, gamma=0.9)
    targets = [1.0, 0.0, 4.0, 2.0]
    expect = 0.0
    for i, t in enumerate(targets, start=1):
        _one(q, 0, 1, t, 1, True)  # terminal: target = r
        a_n = 1.0 / (1.0 + i)  # n counts the visit being made
        expect = (1 - a_n) * expect + a_n * t
        assert q.q[0, 0, 1] == pytest.approx(expect)
        assert q.n[0, 0, 1] == i
    # the schedule makes Q the mean of the zero start and the targets
    assert q.q[0, 0, 1] == pytest.approx(sum(targets) / (len(targets) + 1))


def test_golden_chain():
    """s0 -a0-> s1 -a0-> s2 (terminal, r = 1), three episodes, values worked out by hand."""
    q = QTable(1, 3, 2, gamma=0.9)
    for _ in range(3):
        _one(q, 0, 0, 0.0, 1, False)
        _one(q, 1, 0, 1.0, 2, True)
    # episode 1: Q(s0)=0 (target 0.9*0), Q(s1)=1/2; episode 2: Q(s0)=0.45/3=0.15, Q(s1)=2/3;
    # episode 3: Q(s0)=0.15+(0.9*2/3-0.15)/4=0.2625, Q(s1)=3/4
    want = np.array([[0.2625, 0.0], [0.75, 0.0], [0.0, 0.0]])
    assert np.allclose(q.q[0], want)
    assert q.n[0].tolist() == [[3, 0], [3, 0], [0, 0]]


def test_terminal_does_not_bootstrap_but_truncation_does():
    q = QTable(1, 2, 1, gamma=0.5)
    q.q[0, 1, 0] = 10.0
    _one(q, 0, 0, 1.0, 1, True)
    assert q.q[0, 0, 0] == pytest.approx(0.5 * 1.0)
    q2 = QTable(1, 2, 1, gamma=0.5)
    q2.q[0, 1, 0] = 10.0
    _one(q2, 0, 0, 1.0, 1, False)
    assert q2.q[0, 0, 0] == pytest.approx(0.5 * (1.0 + 0.5 * 10.0))


def test_independent_tables_do_not_mix():
    q = QTable(2, 1, 1)
    _one(q, 0, 0, 1.0, 0, True, table=1)
    assert q.q[0, 0, 0] == 0.0 and q.q[1, 0, 0] == pytest.approx(0.5)


@pytest.mark.parametrize("lr", [None, 0.3])
def test_batched_duplicates_equal_sequential_updates(lr):
    rng = np.random.default_rng(0)
    n = 40
    states = rng.integers(0, 3, n)
    actions = rng.integers(0, 2, n)
    rewards = rng.normal(size=n)
    if lr is not None:  # a constant rate is exact when the targets of a pair agree: one reward per pair
        rewards = (states * 2 + actions).astype(float)
    term = np.ones(n, bool)
    zeros = np.zeros(n, np.int64)
    batch = QTable(1, 3, 2, learning_rate=lr)
    batch.q[...] = rng.normal(size=(1, 3, 2))
    seq = QTable(1, 3, 2, learning_rate=lr)
    seq.q[...] = batch.q
    batch.update(zeros, states, actions, rewards, states, term)
    for i in range(n):
        _one(seq, states[i], actions[i], rewards[i], states[i], True)
    assert np.allclose(batch.q, seq.q)
    assert (batch.n == seq.n).all()


def test_unique_path_equals_general_path():
    rng = np.random.default_rng(1)
    tables = np.arange(5)
    states, actions = rng.integers(0, 4, 5), rng.integers(0, 3, 5)
    r, s2, term = rng.normal(size=5), rng.integers(0, 4, 5), rng.random(5) < 0.5
    a, b = QTable(5, 4, 3), QTable(5, 4, 3)
    for _ in range(3):
        a.update(tables, states, actions, r, s2, term, unique=True)
        b.update(tables, states, actions, r, s2, term, unique=False)
    assert np.allclose(a.q, b.q) and (a.n == b.n).all()


def test_bad_shapes_and_values_raise():
    with pytest.raises(ValueError, match="n_states"):
        QTable(1, 0, 6)
    with pytest.raises(ValueError, match="gamma"):
        QTable(1, 2, 2, gamma=1.0)
    q = QTable(1, 2, 2)
    with pytest.raises(ValueError, match="shape"):
        q.load_state_dict(np.zeros((1, 3, 2)), np.zeros((1, 3, 2), np.int32))
    with pytest.raises(ValueError, match="non-finite"):
        q.load_state_dict(np.full((1, 2, 2), np.nan), np.zeros((1, 2, 2), np.int32))


def test_copies_and_pickles_rebuild_the_views_over_one_copy_of_the_tables():
    import copy
    import pickle

    q = QTable(2, 50, 6)
    q.update(np.array([0, 1]), np.array([3, 7]), np.array([2, 5]), np.array([1.0, -1.0]), np.array([4, 8]),
             np.array([False, True]))
    one_table = q.q.nbytes + q.n.nbytes
    assert len(pickle.dumps(q)) < 1.5 * one_table  # the flat views are not stored beside the tables
    for c in (copy.deepcopy(q), pickle.loads(pickle.dumps(q))):
        np.testing.assert_array_equal(c.q, q.q)
        np.testing.assert_array_equal(c.n, q.n)
        assert not np.shares_memory(c.q, q.q)
        for view, base in ((c.q_rows, c.q), (c.n_rows, c.n), (c._q_flat, c.q), (c._n_flat, c.n)):
            assert np.shares_memory(view, base)  # the copy's views read and write its own tables
        c.update(np.array([0]), np.array([3]), np.array([2]), np.array([5.0]), np.array([4]), np.array([True]))
        assert c.q[0, 3, 2] != q.q[0, 3, 2]  # and the original is untouched
