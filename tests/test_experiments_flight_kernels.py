"""The flights engine's book-keeping kernels equal their numpy formulations, number for number."""

from __future__ import annotations

import numpy as np
import pytest

from experiments import _flight_kernels as _fk
from swarmpqa.codes import OUTCOME_COLLISION, OUTCOME_TIMEOUT, OUTCOMES


def _numpy_book(rows, step, t):
    """The book-keeping as numpy operations (the engine's formulation before it was compiled)."""
    lane, robot, behaviour, learn_row = rows
    rew, term, trunc, outcome_in, contacts_in = step
    steps, returns, contacts, outcome, done_at, counts, switches, ended, last = t
    L, nb = len(steps), counts.shape[1]
    stepped = np.zeros(L, bool)
    stepped[lane] = True
    steps += stepped
    returns += rew
    contacts += contacts_in
    done = term[lane, robot] | trunc[lane, robot]
    code = outcome_in[lane, robot].astype(np.int64)
    el, er = lane[done], robot[done]
    fallback = np.where(trunc[el, er], OUTCOME_TIMEOUT, OUTCOME_COLLISION)
    outcome[el, er] = np.where(code[done] > 0, code[done], fallback)
    done_at[el, er] = steps[el]
    counts += np.bincount(lane * nb + behaviour, minlength=L * nb).reshape(L, nb)
    prev = last[lane, robot]
    switches += np.bincount(lane, weights=(prev >= 0) & (prev != behaviour), minlength=L).astype(np.int64)
    last[lane, robot] = behaviour
    counted = np.where(learn_row, code > 0, done)
    final = np.where(code > 0, code, np.where(trunc[lane, robot], OUTCOME_TIMEOUT, OUTCOME_COLLISION))
    out = np.where(learn_row, code, final)
    idx = (lane[counted] * len(OUTCOMES) + out[counted] - 1) * nb + behaviour[counted]
    ended += np.bincount(idx, minlength=ended.size).reshape(ended.shape)
    last[el, er] = -1
    return stepped


def _tallies(L, n, nb, rng):
    return [rng.integers(0, 9, L), rng.normal(size=(L, n)), rng.integers(0, 3, (L, n, 3)),
            rng.integers(0, 4, (L, n)), rng.integers(0, 50, (L, n)), rng.integers(0, 9, (L, nb)),
            rng.integers(0, 9, L), rng.integers(0, 9, (L, len(OUTCOMES), nb)), rng.integers(-1, nb, (L, n))]


@pytest.mark.parametrize("seed", range(6))
def test_the_book_kernel_equals_the_numpy_formulation(seed):
    rng = np.random.default_rng(seed)
    L, n, nb = 7, 5, 3
    alive = rng.random((L, n)) < 0.6
    alive[rng.integers(L)] = False  # a lane with no flight this step
    lane, robot = (a.astype(np.int64) for a in np.nonzero(alive))
    m = len(lane)
    rows = (lane, robot, rng.integers(0, nb, m), rng.random(m) < 0.5)
    term, trunc = rng.random((L, n)) < 0.2, rng.random((L, n)) < 0.1
    step = (np.where(alive, rng.normal(size=(L, n)), 0.0), term & alive, trunc & alive,
            np.where(alive & (rng.random((L, n)) < 0.3), rng.integers(1, len(OUTCOMES) + 1, (L, n)), 0).astype(np.int8),
            np.where(alive[..., None], rng.integers(0, 2, (L, n, 3)), 0))
    want = _tallies(L, n, nb, np.random.default_rng(100 + seed))
    got = [a.copy() for a in want]
    stepped_want = _numpy_book(rows, step, want)
    stepped_got = _fk.book(rows, step, tuple(got))
    assert np.array_equal(stepped_got, stepped_want)
    for name, a, b in zip(_fk.Tallies._fields, got, want):
        assert np.array_equal(a, b), name


def _numpy_rows(in_space, group):
    """The step's rows as numpy operations (the engine's formulation before it was compiled)."""
    lane, robot = np.nonzero(in_space & (group >= 0)[:, None])
    key = group[lane]
    order = np.argsort(key, kind="stable")
    lane, robot, key = lane[order], robot[order], key[order]
    per_lane = np.bincount(lane, minlength=len(group))
    bounds = [0, *(np.flatnonzero(key[1:] != key[:-1]) + 1).tolist(), len(lane)] if len(lane) else [0]
    return lane, robot, key, per_lane, per_lane[lane] == 1, bounds, (key % 2) == 0


@pytest.mark.parametrize("seed", range(8))
def test_the_rows_kernel_equals_the_numpy_formulation(seed):
    rng = np.random.default_rng(seed)
    L, n = 9, 4
    in_space = rng.random((L, n)) < 0.5
    in_space[rng.integers(L)] = [True, False, False, False]  # a lane with one robot left
    group = rng.integers(-1, 4, L)  # -1: no flight; groups 0..3 in any lane order, some absent
    got = _fk.rows_of(in_space, group)
    want = _numpy_rows(in_space, group)
    for name, a, b in zip(("lane", "robot", "key", "per_lane", "alone"), got, want):
        assert np.array_equal(a, b), name
    assert got[5].tolist() == want[5]
    assert np.array_equal(got[6], want[6])  # the training rows


@pytest.mark.parametrize("seed", range(4))
def test_the_finished_lanes_are_those_that_stepped_and_have_no_robot_left(seed):
    rng = np.random.default_rng(seed)
    per_lane = rng.integers(0, 3, 12)
    after = rng.random((12, 3)) < 0.3
    want = np.flatnonzero((per_lane > 0) & ~after.any(axis=1)).tolist()
    assert _fk.finished_lanes(per_lane, after) == want


def _rows(rng, L, n, m):
    flat = np.sort(rng.choice(L * n, size=m, replace=False))
    return flat // n, flat % n


@pytest.mark.parametrize("seed", range(6))
def test_the_gather_kernel_equals_fancy_indexing(seed):
    rng = np.random.default_rng(seed)
    L, n, D, T = 5, 4, 9, 5
    lane, robot = _rows(rng, L, n, int(rng.integers(0, L * n)))
    obs = rng.normal(size=(L, n, D)).astype(np.float32)
    term, trunc = rng.random((L, n)) < 0.3, rng.random((L, n)) < 0.3
    terms = rng.normal(size=(L, n, T))
    cols = rng.permutation(T)[:4].astype(np.int64)
    learning, alone = rng.random(len(lane)) < 0.5, rng.random(len(lane)) < 0.5
    in_space = rng.random((L, n)) < [0.0, 0.2, 0.9, 1.0][seed % 4]
    x, terminal, done, got, one = _fk.gather(lane, robot, learning, alone, in_space, obs, term, trunc, terms, cols)
    assert x.dtype == np.float32 and np.array_equal(x, obs[lane, robot])
    assert np.array_equal(terminal, term[lane, robot])
    assert np.array_equal(done, term[lane, robot] | trunc[lane, robot])
    assert np.array_equal(got, terms[lane, robot][:, cols])
    assert np.array_equal(one, np.where(learning, alone, in_space.sum(axis=1)[lane] == 1))


def _context(rng, m):
    return (rng.integers(0, 50, m), rng.integers(0, 500, m), rng.integers(0, 9, (m, 7)),
            rng.random((m, 3, 6)) < 0.5, rng.random((m, 3)) < 0.5)


@pytest.mark.parametrize("seed", range(8))
def test_the_kept_rows_are_the_numpy_mask_and_take(seed):
    rng = np.random.default_rng(seed)
    L, m = 6, int(rng.integers(0, 20))
    was = np.sort(rng.integers(0, L, m))
    p = [0.0, 0.3][seed % 2]  # every row kept, or some dropped
    done, fresh = rng.random(m) < p, rng.random(L) < p
    group = np.where(rng.random(L) < p, 3, 2).astype(np.int64)
    ctx = _context(rng, m)
    kept = _fk.kept_rows(done, was, fresh, group, 2, *ctx)
    keep = ~done & ~fresh[was] & (group[was] == 2)
    assert len(kept) == len(ctx)
    for a, b in zip(kept, ctx):
        assert np.array_equal(a, b[keep]) and a.dtype == b.dtype
        assert (a is b) == bool(keep.all())  # all kept: the arrays themselves


@pytest.mark.parametrize("seed", range(6))
def test_merged_rows_interleave_as_masked_assignment_does(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 15))
    new = rng.random(m) < 0.4
    kept, fresh = _context(rng, int((~new).sum())), _context(rng, int(new.sum()))
    for a, b in zip(kept, fresh):
        want = np.empty((m,) + a.shape[1:], a.dtype)
        want[~new], want[new] = a, b
        got = _fk.merged(new, a, b)
        assert got.dtype == a.dtype and np.array_equal(got, want)
