"""Tests of policies.replay."""

import numpy as np
import pytest

from policies.replay import ReplayBuffer


def _batch(start, m, d=3):
    obs = np.arange(start, start + m, dtype=np.float32)[:, None].repeat(d, 1)
    return obs, np.arange(m) % 6, np.full(m, 0.5), obs + 1, np.zeros(m)


def test_ring_buffer_overwrites_the_oldest_rows():
    buf = ReplayBuffer(5, 3, np.random.default_rng(0))
    buf.add(*_batch(0, 4))
    assert len(buf) == 4
    buf.add(*_batch(4, 3))                                  # rows 4, 5, 6: 5 and 6 overwrite 0 and 1
    assert len(buf) == 5 and buf.pos == 2
    assert sorted(buf.obs[:, 0].tolist()) == [2, 3, 4, 5, 6]
    assert np.all(buf.next_obs == buf.obs + 1)


def test_sample_shapes_and_seeded_draws():
    a, b = (ReplayBuffer(100, 3, np.random.default_rng(7)) for _ in range(2))
    for buf in (a, b):
        buf.add(*_batch(0, 50))
    sa, sb = a.sample(16), b.sample(16)
    assert [x.shape for x in sa] == [(16, 3), (16,), (16,), (16, 3), (16,)]
    assert all(np.array_equal(x, y) for x, y in zip(sa, sb))
    assert np.all(sa[0][:, 0] < 50)


def test_validation():
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, 3, np.random.default_rng())
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(4, 3, np.random.default_rng()).sample(2)
