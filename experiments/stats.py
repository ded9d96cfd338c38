"""Statistics shared by the studies' reports: intervals over seeds, paired comparisons, verdicts.

The unit of every interval and test is a *seed* (or another independent replicate the caller groups by):
a study first reduces its raw rows to one number per unit, then calls these functions on those numbers.

* :func:`mean_ci` -- the mean over units with a percentile-bootstrap interval (``scipy.stats.bootstrap``):
  the bounds are means of resampled units, so they never leave the range of the data (a rate stays in
  [0, 1], a count stays >= 0), unlike a Student-t interval on a handful of seeds.
* :func:`compare` -- ``a`` against ``b``: the mean difference with a bootstrap interval, and the paired t and
  Wilcoxon signed-rank tests (paired units: same seeds and maps) or Welch's and the Mann-Whitney U test.
  A test that is undefined (fewer than two units, zero spread of the differences) gives NaN, never 0.
* :func:`decision` -- the reading of a comparison: a direction only where the test is significant and there
  are at least :data:`MIN_UNITS` units; otherwise "no detectable difference" or "too few units".
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from scipy import stats as sps

LEVEL = 0.95
ALPHA = 0.05
MIN_UNITS = 5  # no verdict from fewer seeds than this
N_RESAMPLES = 9999
_BOOT_SEED = 20060101  # fixed: a report's intervals are a function of its tables

DECISIONS = ("higher", "lower", "no detectable difference", "too few units", "no data")


def finite(values: Iterable[float | None]) -> np.ndarray:
    """The finite values as a float array (``None`` and NaN dropped)."""
    return np.asarray([float(v) for v in values if v is not None and np.isfinite(float(v))], float)


def _bootstrap(samples: tuple[np.ndarray, ...], statistic, paired: bool, level: float) -> tuple[float, float]:
    res = sps.bootstrap(samples, statistic, n_resamples=N_RESAMPLES, paired=paired, vectorized=True,
                          confidence_level=level, method="percentile", rng=np.random.default_rng(_BOOT_SEED))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def mean_ci(values: Iterable[float | None], level: float = LEVEL) -> tuple[float, float, float, int]:
    """``(mean, low, high, n)`` over the ``n`` finite ``values`` (one per unit), percentile bootstrap.

    One unit gives NaN bounds (no interval from one seed), none gives NaN throughout; equal values give
    the zero-width interval ``(m, m)``.
    """
    x = finite(values)
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(x.mean())
    if n == 1:
        return m, math.nan, math.nan, 1
    if np.all(x == x[0]):
        return m, m, m, n
    lo, hi = _bootstrap((x,), _mean, paired=False, level=level)
    return m, min(lo, m), max(hi, m), n


def _diff_of_means(a, b, axis=-1):
    return np.mean(a, axis=axis) - np.mean(b, axis=axis)


def compare(a: Sequence[float | None], b: Sequence[float | None], paired: bool = False,
            level: float = LEVEL) -> dict[str, float]:
    """``mean(a) - mean(b)`` with its bootstrap interval and two-sided tests.

    ``paired``: ``a[i]`` and ``b[i]`` belong to the same unit (seed, map); units where either value is
    missing are dropped from both, so ``n`` counts the units compared. Returns ``n``, ``n_a``, ``n_b``,
    ``diff``, ``diff_lo``, ``diff_hi`` and either ``paired_p`` (paired t) and ``wilcoxon_p`` or
    ``welch_p`` and ``mannwhitney_p``; ``p`` is the primary one, named in ``test``: the paired t-test
    (Welch's unpaired), or the rank test where the t-test is undefined (all differences equal).
    """
    a_ = np.asarray([math.nan if v is None else float(v) for v in a], float)
    b_ = np.asarray([math.nan if v is None else float(v) for v in b], float)
    if paired:
        if len(a_) != len(b_):
            raise ValueError(f"paired comparison needs equal lengths, got {len(a_)} and {len(b_)}")
        keep = np.isfinite(a_) & np.isfinite(b_)
        a_, b_ = a_[keep], b_[keep]
    else:
        a_, b_ = a_[np.isfinite(a_)], b_[np.isfinite(b_)]
    out = {"n": float(min(len(a_), len(b_))), "n_a": float(len(a_)), "n_b": float(len(b_)), "diff": math.nan,
           "diff_lo": math.nan, "diff_hi": math.nan, "p": math.nan, "test": ""}
    out.update({"paired_p": math.nan, "wilcoxon_p": math.nan} if paired else
               {"welch_p": math.nan, "mannwhitney_p": math.nan})
    if len(a_) == 0 or len(b_) == 0:
        return out
    out["diff"] = float(a_.mean() - b_.mean())
    if paired:
        out.update(_paired(a_, b_, level))
        first, second = ("paired_p", "paired t"), ("wilcoxon_p", "Wilcoxon signed-rank")
    else:
        out.update(_unpaired(a_, b_, level))
        first, second = ("welch_p", "Welch t"), ("mannwhitney_p", "Mann-Whitney U")
    for key, name in (first, second):
        if np.isfinite(out[key]):
            out["p"], out["test"] = out[key], name
            break
    return out


def _paired(a: np.ndarray, b: np.ndarray, level: float) -> dict[str, float]:
    d = a - b
    res: dict[str, float] = {}
    if len(d) < 2:
        return res
    if np.all(d == d[0]):
        res["diff_lo"] = res["diff_hi"] = float(d[0])  # no spread: the t-test is undefined (NaN), not p = 0
    else:
        res["diff_lo"], res["diff_hi"] = _bootstrap((d,), _mean, paired=False, level=level)
        res["paired_p"] = float(sps.ttest_rel(a, b).pvalue)
    if np.any(d != 0):
        res["wilcoxon_p"] = float(sps.wilcoxon(a, b).pvalue)
    return res


def _unpaired(a: np.ndarray, b: np.ndarray, level: float) -> dict[str, float]:
    res: dict[str, float] = {}
    if len(a) < 2 or len(b) < 2:
        return res
    if np.all(a == a[0]) and np.all(b == b[0]):
        res["diff_lo"] = res["diff_hi"] = float(a[0] - b[0])
        return res
    res["diff_lo"], res["diff_hi"] = _bootstrap((a, b), _diff_of_means, paired=False, level=level)
    if a.var(ddof=1) + b.var(ddof=1) > 0:
        res["welch_p"] = float(sps.ttest_ind(a, b, equal_var=False).pvalue)
    res["mannwhitney_p"] = float(sps.mannwhitneyu(a, b, alternative="two-sided").pvalue)
    return res


def decision(test: Mapping[str, float], alpha: float = ALPHA, min_units: int = MIN_UNITS) -> str:
    """One of :data:`DECISIONS` for a :func:`compare` result: ``higher`` / ``lower`` (``a`` than ``b``)
    only when ``p < alpha`` over at least ``min_units`` units."""
    diff = test.get("diff", math.nan)
    if not np.isfinite(diff):
        return "no data"
    if test.get("n", 0) < min_units:
        return "too few units"
    p = test.get("p", math.nan)
    if not (np.isfinite(p) and p < alpha):
        return "no detectable difference"
    return "higher" if diff > 0 else "lower"


def verdict(test: Mapping[str, float], alpha: float = ALPHA, min_units: int = MIN_UNITS) -> str:
    """A short plain-words reading of :func:`compare`'s result for a table cell."""
    d = decision(test, alpha, min_units)
    diff, p = test.get("diff", math.nan), test.get("p", math.nan)
    if d == "no data":
        return "no data"
    if d == "too few units":
        return f"difference {diff:+.3g}; no verdict from {int(test.get('n', 0))} unit(s) (< {min_units})"
    ptext = f"p = {p:.2g}" if np.isfinite(p) else "p undefined"
    if d == "no detectable difference":
        return f"no detectable difference ({diff:+.3g}, {ptext})"
    return f"{d} by {abs(diff):.3g} ({ptext})"
