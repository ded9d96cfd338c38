"""Whether numpy's ``exp`` and ``arctan2`` are libm's on this machine (what the learner's kernels take).

The numpy formulation of the layered learner (``agent.compiled = None``) rounds with numpy's ufuncs; the
kernels, which define the learner, with libm's. They agree bit for bit only where numpy does not dispatch
loops of its own (AVX-512) and numba does not vectorise with SVML: the tests that compare the two run
where :func:`libm_matches_numpy` holds and are skipped elsewhere, saying why.
"""

from __future__ import annotations

import functools

import numpy as np


@functools.cache
def libm_matches_numpy() -> bool:
    """Compare both on a fixed probe of 30,000 values (signed zeros, infinities, the ranges the learner meets)."""
    import numba

    from swarmpqa.learning import _context_kernels as _ck
    from swarmpqa.learning import _select_kernels as _sel

    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as features
    if numba.config.USING_SVML or any(features.get(f) for f in ("AVX512F", "AVX512_SKX")):
        return False
    rng = np.random.default_rng(20261216)
    special = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, 5e-324, -5e-324, 1e-300, 1e300])
    z = np.concatenate([-rng.exponential(3.0, 10_000), -rng.exponential(300.0, 2_000), -special[:8] ** 2])
    ang = rng.uniform(-np.pi, np.pi, 8_000)
    y = np.concatenate([rng.normal(size=6_000), np.sin(ang), rng.choice(special, 2_000)])
    x = np.concatenate([rng.normal(size=6_000), np.cos(ang), rng.choice(special, 2_000)])
    same = np.array_equal(np.exp(z).view(np.int64), _sel.exp_all(z).view(np.int64))
    return bool(same and np.array_equal(np.arctan2(y, x).view(np.int64), _ck.atan2_all(y, x).view(np.int64)))
