"""Command-line helpers shared by the experiments: list-valued flags with clear errors, worker counts,
budgets, and the mapping from a study's (policy, strategy) to a registered policy and its options (the
strategy names are the layered learner's own vocabulary, :mod:`swarmpqa.learning.config`)."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from swarmpqa.learning.config import STRATEGY_ALIASES, STRATEGY_NAMES, canonical_strategy

LAYERED = "layered"
NO_STRATEGY = "-"
# every name --strategies accepts: the layered learner's strategy vocabulary, aliases included
STRATEGY_CHOICES = (*STRATEGY_NAMES, *STRATEGY_ALIASES)


def canonical_method(policy: str, strategy: str) -> tuple[str, str]:
    """``(policy, strategy)`` with the strategy in the vocabulary's own spelling (``random`` -> ``ra``);
    raises ``ValueError`` for an unknown strategy, or any strategy but ``"-"`` for another policy."""
    if policy == LAYERED:
        return policy, canonical_strategy(strategy)
    if strategy != NO_STRATEGY:
        raise ValueError(f"policy {policy!r} takes no strategy, got {strategy!r}")
    return policy, strategy


def policy_options(policy: str, strategy: str) -> tuple[str, dict[str, Any]]:
    """The registry name and factory options for ``policy`` run with ``strategy``.

    The layered learner takes a name of ``swarmpqa.learning.config.STRATEGY_NAMES`` (or an alias) and
    passes it on unchanged; every other registered policy runs with its defaults and the strategy ``"-"``.
    """
    policy, strategy = canonical_method(policy, strategy)
    return (policy, {"strategy": strategy}) if policy == LAYERED else (policy, {})


def list_of(conv: Callable[[str], Any], what: str, choices: Sequence[Any] | None = None,
            lo: float | None = None, hi: float | None = None) -> Callable[[str], list[Any]]:
    """An argparse ``type=`` that parses ``"a,b,c"`` into a non-empty, duplicate-free list.

    Each item is converted with ``conv`` and checked against ``choices`` or the closed range ``[lo, hi]``;
    a bad item raises ``argparse.ArgumentTypeError`` naming it, so argparse prints a clear usage error.
    """
    def parse(text: str) -> list[Any]:
        items = [t.strip() for t in str(text).split(",")]
        if not any(items):
            raise argparse.ArgumentTypeError(f"expected a comma-separated list of {what}, got {text!r}")
        if not all(items):
            raise argparse.ArgumentTypeError(f"an empty {what} in {text!r} (two commas, or one at an end)")
        out = []
        for t in items:
            try:
                v = conv(t)
            except ValueError as err:
                raise argparse.ArgumentTypeError(f"{t!r} is not a valid {what} ({err})") from None
            if choices is not None and v not in choices:
                raise argparse.ArgumentTypeError(f"{t!r} is not a known {what}; choose from "
                                                 f"{', '.join(map(str, choices))}")
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                raise argparse.ArgumentTypeError(f"{what} {t!r} must lie in [{lo}, {hi}]")
            if v in out:
                raise argparse.ArgumentTypeError(f"{what} {t!r} is given twice")
            out.append(v)
        return out

    return parse


def strategy_list() -> Callable[[str], list[str]]:
    """An argparse ``type=`` for ``--strategies``: names of the vocabulary (aliases allowed), each turned
    into its canonical spelling, so ``ra,random`` is one strategy given twice."""
    return list_of(canonical_strategy, "strategy")


def bounded_int(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An argparse ``type=`` for an int in ``[lo, hi]``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"{v} must lie in [{lo}, {hi if hi is not None else 'inf'}]")
        return v

    return parse


def fill_budget(args: Any, budget: dict[str, Any]) -> None:
    """Set every flag the user left at ``None`` to (a copy of) its value in ``budget``."""
    for k, v in budget.items():
        if getattr(args, k) is None:
            setattr(args, k, list(v) if isinstance(v, list) else v)


def default_workers() -> int:
    """One worker per CPU this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def out_dir(arg: str | None, experiment: str) -> Path:
    """``--out`` as an absolute path, defaulting to ``runs/<experiment>`` under the working directory."""
    return (Path(arg) if arg else Path.cwd() / "runs" / experiment).expanduser().resolve()


def writable_out_dir(arg: str | None, experiment: str) -> Path:
    """:func:`out_dir`, created and checked writable before any work starts (a training run must not end in
    an unwritable folder); ``SystemExit`` naming ``--out`` and the OS's reason otherwise."""
    path = out_dir(arg, experiment)
    if path.exists() and not path.is_dir():
        raise SystemExit(f"error: --out {path} is a file, not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise SystemExit(f"error: --out {path} cannot be written ({err.strerror or err})") from None
    return path


def check_training_args(args: Any, integers: Sequence[str]) -> None:
    """The checks the library examples' frozen ``Args`` share, in ``__post_init__``: ``integers`` (field
    names) are ints >= 1, named as their flags (``max_steps`` -> ``max-steps``); ``hidden`` layer widths,
    ``lr`` > 0, ``seed`` >= 0; the env options (``agents``, ``density``, ``max_steps``) make a valid env; and
    ``device`` is one this torch build and machine have. A bad value is a ``ValueError`` naming it."""
    from policies.common import layer_widths
    from policies.qnet import pick_device  # torch: the examples need it anyway
    from swarmpqa import validation as check
    from swarmpqa.config import config_from_kwargs

    for name in integers:
        object.__setattr__(args, name, check.integer(getattr(args, name), name.replace("_", "-"), lo=1))
    object.__setattr__(args, "hidden", layer_widths(args.hidden, "hidden"))
    object.__setattr__(args, "lr", check.number(args.lr, "lr", lo=0, lo_open=True))
    object.__setattr__(args, "seed", check.integer(args.seed, "seed", lo=0))
    config_from_kwargs(n_agents=args.agents, obstacle_density=args.density, max_steps=args.max_steps)
    pick_device(args.device, "device")


def checked(parser: argparse.ArgumentParser, make: Callable[[], Any]) -> Any:
    """``make()``, a ``ValueError`` from its validation becoming ``parser.error`` (usage, the message naming
    the field, exit status 2) rather than a traceback."""
    try:
        return make()
    except ValueError as err:
        parser.error(str(err))


def limit_threads() -> None:
    """One BLAS/torch thread per worker process (inherited by spawned workers): the machine is shared."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
