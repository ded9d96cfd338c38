"""Tidy-table helpers and the text formats of the reports (markdown tables, ``mean [low, high]`` cells)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from experiments import stats


def group_by(rows: Iterable[Mapping[str, Any]], keys: Sequence[str]) -> dict[tuple, list[Mapping[str, Any]]]:
    """Rows grouped by the tuple of their ``keys`` values, groups in first-seen order."""
    out: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        out.setdefault(tuple(row[k] for k in keys), []).append(row)
    return out


def nanmean(xs: Iterable[float | None]) -> float:
    """Mean of the finite values, NaN when there are none (no warning)."""
    arr = np.asarray([float(x) for x in xs if x is not None and np.isfinite(float(x))], float)
    return float(arr.mean()) if arr.size else math.nan


def mean_rows(rows: Iterable[Mapping[str, Any]], keys: Sequence[str], metrics: Iterable[str],
              bounds: Callable[[str], tuple[float, float]] = lambda _m: (-math.inf, math.inf)) -> list[dict[str, Any]]:
    """One row per group of ``keys``: its ``seeds`` (rows in the group), and per metric the mean over the group
    with its 95 % t-interval (``m``, ``m_lo``, ``m_hi``, ``m_n``: :func:`experiments.stats.mean_ci`, clipped to
    ``bounds(m)``)."""
    metrics = list(metrics)
    out = []
    for key, grp in group_by(rows, keys).items():
        row: dict[str, Any] = {**dict(zip(keys, key)), "seeds": len(grp)}
        for m in metrics:
            mean, lo, hi, n = stats.mean_ci((g[m] for g in grp), bounds=bounds(m))
            row.update({m: mean, f"{m}_lo": lo, f"{m}_hi": hi, f"{m}_n": n})
        out.append(row)
    return out


def fmt_ci(m: float, lo: float, hi: float, digits: int = 3) -> str:
    """``"12.3 [10.1, 14.5]"``; a missing bound prints as ``"12.3 [n/a]"``, a missing mean as ``"n/a"``."""
    if not np.isfinite(m):
        return "n/a"
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return f"{m:.{digits}g} [n/a]"
    return f"{m:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def fmt_metric(row: Mapping[str, Any], metric: str, digits: int = 3) -> str:
    """:func:`fmt_ci` of ``row[metric]`` with its ``_lo``/``_hi`` bounds (a results-table row); where the
    row says the metric was defined for fewer of its ``seeds`` (``<metric>_n``), ``" (3 of 5 seeds)"``
    follows, so a reader sees which seed set the cell and its paired test stand on."""
    text = fmt_ci(row[metric], row[f"{metric}_lo"], row[f"{metric}_hi"], digits)
    n, seeds = row.get(f"{metric}_n"), row.get("seeds")
    if n is not None and seeds is not None and 0 < int(n) < int(seeds):
        text += f" ({int(n)} of {int(seeds)} seeds)"
    return text


def fmt_diff(test: Mapping[str, Any], digits: int = 3) -> str:
    """:func:`fmt_ci` of a comparison's difference and its interval (``n/a`` where missing)."""
    return fmt_ci(test.get("diff", math.nan), test.get("diff_lo", math.nan), test.get("diff_hi", math.nan),
                  digits)


def banner(quick: bool, seeds: int, min_units: int) -> list[str]:
    """The lines that open a summary whose numbers cannot carry a verdict: a ``--quick`` smoke run, or a
    run with fewer than ``min_units`` seeds (none for a real run)."""
    if quick:
        return ["> **Smoke run (`--quick`)**: a tiny budget that tests the pipeline; the numbers below mean nothing "
                "and no verdict is drawn.", ""]
    if seeds < min_units:
        return [f"> **{plural(seeds, 'seed')} per setting**: fewer than {min_units}, so intervals are wide or missing "
                "and no verdict is drawn; run more seeds (`--seeds`) for conclusions.", ""]
    return []


def opening(title: str, quick: bool, seeds: int, min_units: int) -> list[str]:
    """A summary's first lines: its ``# title`` heading, then the :func:`banner` (if any)."""
    return [f"# {title}", "", *banner(quick, seeds, min_units)]


def plural(n: int, word: str, words: str | None = None) -> str:
    """``"1 seed"``, ``"5 seeds"`` (``words``: an irregular plural)."""
    return f"{n} {word if n == 1 else words or word + 's'}"


def caption(text: str) -> list[str]:
    """A table's caption line (italic, before the table) and a blank line."""
    return [f"*{text}*", ""]


def _cell(value: Any) -> str:
    """A table cell's text: ``|`` escaped (a name with a bar must not shift the columns), one line."""
    return str(value).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured markdown table (``|`` in a cell escaped as ``\\|``)."""
    lines = ["| " + " | ".join(_cell(h) for h in headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)
