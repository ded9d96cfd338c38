"""Whether the numpy formulation of the layered learner rounds as its kernels do on this machine.

The numpy formulation (``tests/_numpy_learner.py``, the oracle the kernels are checked against) takes its
``exp`` and ``arctan2`` from :mod:`swarmpqa.libm`, the C library's, as the kernels do, so the two agree bit
for bit on every machine (numpy's own AVX-512 loops, which round otherwise, are not on either path), unless
numba vectorises with SVML. The tests that compare the two run where :func:`libm_matches_numpy` holds and
are skipped elsewhere, saying why.
"""

from __future__ import annotations

import functools

import numpy as np


@functools.cache
def libm_matches_numpy() -> bool:
    """Compare both on a fixed probe of 30,000 values (signed zeros, infinities, the ranges the learner meets)."""
    import numba

    from swarmpqa import libm
    from swarmpqa.learning import _context_kernels as _ck
    from swarmpqa.learning import _select_kernels as _sel

    if numba.config.USING_SVML:
        return False
    rng = np.random.default_rng(20261216)
    special = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, 5e-324, -5e-324, 1e-300, 1e300])
    z = np.concatenate([-rng.exponential(3.0, 10_000), -rng.exponential(300.0, 2_000), -special[:8] ** 2])
    ang = rng.uniform(-np.pi, np.pi, 8_000)
    y = np.concatenate([rng.normal(size=6_000), np.sin(ang), rng.choice(special, 2_000)])
    x = np.concatenate([rng.normal(size=6_000), np.cos(ang), rng.choice(special, 2_000)])
    same = np.array_equal(libm.exp(z).view(np.int64), _sel.exp_all(z).view(np.int64))
    return bool(same and np.array_equal(libm.arctan2(y, x).view(np.int64), _ck.atan2_all(y, x).view(np.int64)))
