"""The one set of value checks behind every config and option of the project.

Each check takes the value and its full name (``"robot.radius"``, ``"LayeredQConfig.gamma"``) and either
returns the value as a plain Python object (so frozen configs compare, hash and serialise the same
whoever built them) or raises a ``ValueError`` that names the field, says what it must be and shows
what it got: ``"robot.radius must be a finite number > 0, got -1"``.

The rules, the same everywhere:

* **numbers** are Python ``int``/``float`` and numpy integer/floating scalars (RL libraries hand over
  ``np.int64`` and ``np.float32``); ``bool`` (Python or numpy), strings, ``None`` and containers are not
  numbers. Integers must be integral types: ``2.0`` is not an int.
* **bools** are ``bool`` and ``numpy.bool_`` only; ``1``, ``"yes"`` and ``None`` are not.
* **sequences** are tuples, lists and 1-D numpy arrays; a string is not a sequence of characters, nor
  a mapping a sequence of its keys. A length bound (``max_len``) is checked before the items are read.
* **memory-sized** values (grid cells, table entries) are bounded by the caller with ``hi=`` before
  anything is allocated, and the message states the limit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from numbers import Integral, Real
from typing import Any

import numpy as np

__all__ = ["ValueCheck", "boolean", "choice", "each", "fail", "from_options", "integer", "is_integer",
           "is_number", "number", "sequence"]

ValueCheck = Callable[[Any, str], Any]


def fail(name: str, must: str, value: Any) -> None:
    """Raise the project's ``ValueError``: ``"<name> must <must>, got <value!r>"``."""
    raise ValueError(f"{name} must {must}, got {value!r}")


def is_number(x: Any) -> bool:
    """A real number (Python or numpy scalar), not a bool."""
    return isinstance(x, (Real, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def is_integer(x: Any) -> bool:
    """An integral number (Python or numpy scalar), not a bool."""
    return isinstance(x, (Integral, np.integer)) and not isinstance(x, (bool, np.bool_))


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:,}, {hi:,}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:,}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:,}"
    return ""


def _in_range(v: float, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> bool:
    if lo is not None and (v <= lo if lo_open else v < lo):
        return False
    return not (hi is not None and (v >= hi if hi_open else v > hi))


def number(value: Any, name: str, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           hi_open: bool = False) -> float:
    """A finite real number in the given range, as a Python ``float``."""
    rng = _range_text(lo, hi, lo_open, hi_open)
    must = f"be a finite number{' ' + rng if rng else ''}"
    if not is_number(value) or not math.isfinite(float(value)):
        fail(name, must, value)
    v = float(value)
    if not _in_range(v, lo, hi, lo_open, hi_open):
        fail(name, must, value)
    return v


def integer(value: Any, name: str, *, lo: int | None = None, hi: int | None = None, why: str = "") -> int:
    """An integer in ``[lo, hi]`` as a Python ``int``; ``why`` explains a memory bound in the message."""
    rng = _range_text(lo, hi, False, False)
    must = f"be an int{' ' + rng if rng else ''}{' (' + why + ')' if why else ''}"
    if not is_integer(value):
        fail(name, must, value)
    v = int(value)
    if not _in_range(v, lo, hi, False, False):
        fail(name, must, value)
    return v


def boolean(value: Any, name: str) -> bool:
    """``True`` or ``False`` (numpy bools too), as a Python ``bool``."""
    if not isinstance(value, (bool, np.bool_)):
        fail(name, "be a bool", value)
    return bool(value)


def choice(value: Any, name: str, options: Sequence[str]) -> str:
    """One of the strings ``options``."""
    if not isinstance(value, str) or value not in options:
        fail(name, f"be one of {tuple(options)}", value)
    return value


def sequence(value: Any, name: str, item: ValueCheck, *, min_len: int = 0, max_len: int,
             what: str = "items") -> tuple:
    """A tuple of ``min_len..max_len`` items, each passed through ``item(x, f"{name}[i]")``.

    Accepts tuples, lists and 1-D numpy arrays; strings, bytes, mappings, sets and ``None`` are rejected
    (a string would otherwise become one item per character).
    """
    must = f"be a tuple of {min_len}..{max_len} {what}"
    if isinstance(value, np.ndarray):
        if value.ndim != 1:
            fail(name, must, value)
        value = value.tolist()
    if not isinstance(value, (tuple, list)):
        fail(name, must, value)
    if not min_len <= len(value) <= max_len:
        fail(name, must, value)
    return tuple(item(x, f"{name}[{i}]") for i, x in enumerate(value))


def each(obj: Any, prefix: str, names: Sequence[str], rule: Callable[..., Any], **bounds: Any) -> None:
    """Pass each field ``names`` of the frozen dataclass ``obj`` through ``rule(value, "prefix.name",
    **bounds)`` and store what it returns (the plain value), so a config's ``__post_init__`` states its
    rules as one line per group: ``each(self, "mappo", ("lr", "clip_epsilon"), number, lo=0, lo_open=True)``.
    A field that is ``None`` stays ``None`` when ``bounds`` has ``optional=True``."""
    optional = bounds.pop("optional", False)
    for name in names:
        value = getattr(obj, name)
        if optional and value is None:
            continue
        object.__setattr__(obj, name, rule(value, f"{prefix}.{name}" if prefix else name, **bounds))


def from_options(cls: type, prefix: str, options: Any) -> Any:
    """``cls(**options)`` for a config dataclass, an option it lacks being a ``ValueError`` that names the
    unknown keys and lists the known ones (``"unknown mappo option(s) ['lr_']; known: [...]"``)."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ValueError(f"unknown {prefix} option(s) {unknown}; known: {sorted(known)}")
    return cls(**options)
