"""How often Python's cyclic garbage collector runs while a study flies and reports.

The study's loops allocate many short-lived objects a step (arrays, tuples, kernels' boxed results, the
report's matplotlib artists), almost none in reference cycles. With the default thresholds the collector
runs its youngest generation every 700 net allocations -- over a thousand times in a 40-run study -- and
its older generations over a heap of long-lived worlds and learners, finding next to nothing.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def few_collections(young: int = 50_000) -> Iterator[None]:
    """Inside the block the collector's youngest generation is collected after ``young`` net allocations
    (the default is 700) and the older ones as their thresholds say after that; the thresholds are restored
    on leaving. Freed objects still go at once (reference counting); only objects in cycles wait longer."""
    old = gc.get_threshold()
    gc.set_threshold(max(young, old[0]), *old[1:])
    try:
        yield
    finally:
        gc.set_threshold(*old)
