"""The clocks the benchmarks share: a step function's rate over a time window, and one call's seconds."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any


def rate(step: Callable[[], int], seconds: float, min_steps: int = 3) -> float:
    """Agent-steps per second of ``step`` (returns agents stepped) over at least ``seconds`` and at least
    ``min_steps`` calls."""
    n, k, t0 = 0, 0, time.perf_counter()
    while True:
        n += step()
        k += 1
        el = time.perf_counter() - t0
        if el >= seconds and k >= min_steps:
            return n / el


def timed(f: Callable[..., Any], *args: Any, clock: Callable[[], float] = time.perf_counter) -> float:
    """Seconds one call ``f(*args)`` takes on ``clock`` (wall time unless told)."""
    t0 = clock()
    f(*args)
    return clock() - t0


def int_list(parser: argparse.ArgumentParser, text: str, flag: str) -> list[int]:
    """``"8,32,128"`` as ints (``""``: none); anything else is ``parser.error`` naming ``flag``."""
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        parser.error(f"{flag} must be comma-separated integers, got {text!r}")
