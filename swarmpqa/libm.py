"""Transcendental functions that round as the C library rounds them, on every machine.

numpy takes its own SIMD loops for float64 ``arctan2``, ``exp`` and ``log`` on CPUs with AVX-512, and they
differ from the C library's in the last bit (measured: 15k of 200k ``arctan2`` values, 9k ``exp`` values);
elsewhere numpy calls the C library. One last bit in a start heading moves a whole trajectory, so the same
seed gave another rollout on such a machine. The env, its scenarios and the policies that steer by an
angle call these instead of numpy's; the layered learner's kernels call the C library themselves.
(``sin``, ``cos``, ``sqrt`` and ``hypot`` round the same under both numpy paths and need no twin.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _arctan2(y: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    for i in range(out.size):
        out[i] = math.atan2(y[i], x[i])


@njit(cache=True)
def _exp(x: np.ndarray, out: np.ndarray) -> None:
    for i in range(out.size):
        out[i] = math.exp(x[i])


def arctan2(y: np.ndarray | float, x: np.ndarray | float) -> np.ndarray:
    """``numpy.arctan2(y, x)`` (broadcast, float64) as the C library's ``atan2`` rounds it."""
    yb, xb = np.broadcast_arrays(np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64))
    out = np.empty(yb.shape, dtype=np.float64)
    _arctan2(np.ascontiguousarray(yb).ravel(), np.ascontiguousarray(xb).ravel(), out.reshape(-1))
    return out


def exp(x: np.ndarray | float) -> np.ndarray:
    """``numpy.exp(x)`` (float64) as the C library's ``exp`` rounds it."""
    xa = np.asarray(x, dtype=np.float64)
    out = np.empty(xa.shape, dtype=np.float64)
    _exp(np.ascontiguousarray(xa).ravel(), out.reshape(-1))
    return out
