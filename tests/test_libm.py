"""swarmpqa.libm: the C library's rounding on every machine, and trajectories that do not depend on numpy's
CPU dispatch."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmpqa import libm

SPECIAL = [0.0, -0.0, 1.0, -1.0, math.inf, -math.inf, 5e-324, 1e-300, 1e300, math.nan]


def _bits(a):
    return np.asarray(a, dtype=np.float64).view(np.int64)


def test_arctan2_and_exp_are_the_c_librarys_bit_for_bit():
    rng = np.random.default_rng(0)
    y = np.concatenate([rng.normal(size=5000) * 10, np.repeat(SPECIAL, len(SPECIAL))])
    x = np.concatenate([rng.normal(size=5000) * 10, np.tile(SPECIAL, len(SPECIAL))])
    assert np.array_equal(_bits(libm.arctan2(y, x)), _bits([math.atan2(a, b) for a, b in zip(y, x)]))
    z = np.concatenate([rng.normal(size=5000) * 30, [0.0, -0.0, -math.inf, -745.2, 709.7]])
    assert np.array_equal(_bits(libm.exp(z)), _bits([math.exp(v) for v in z]))


@settings(max_examples=50, deadline=None)
@given(shape=st.sampled_from([(), (3,), (2, 3), (4, 1)]), other=st.sampled_from([(), (3,), (1, 3)]))
def test_shapes_broadcast_like_numpy(shape, other):
    rng = np.random.default_rng(1)
    y, x = rng.normal(size=shape), rng.normal(size=other)
    assert libm.arctan2(y, x).shape == np.arctan2(y, x).shape
    assert np.allclose(libm.arctan2(y, x), np.arctan2(y, x), rtol=1e-15, atol=0)
    sliced = rng.normal(size=(4, 6))[:, ::2]  # not contiguous
    assert np.array_equal(libm.exp(sliced), [[math.exp(v) for v in row] for row in sliced])
    assert libm.exp(0.5).shape == () and float(libm.exp(0.5)) == math.exp(0.5)


def _has_avx512() -> bool:
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as features
    return bool(features.get("AVX512F"))


@pytest.mark.skipif(not _has_avx512(), reason="this CPU has no AVX-512: numpy takes the C library's arctan2 "
                                              "and exp here anyway, so there is no other dispatch to compare")
def test_the_golden_rollouts_do_not_depend_on_numpys_avx512_loops():
    # numpy's own AVX-512 arctan2 / exp round differently from the C library; the env and the learner must
    # not see it: the golden digests pass with those loops switched off too
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SKX AVX512F"}
    root = Path(__file__).resolve().parents[1]
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/test_env_golden.py",
                          "tests/test_learning_golden.py"], cwd=root, env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
