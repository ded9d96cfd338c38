"""Statistics shared by the studies' reports: intervals over seeds, paired comparisons, verdicts.

The unit of every interval and test is a *seed* (or another independent replicate the caller groups by):
a study first reduces its raw rows to one number per unit, then calls these functions on those numbers.

* :func:`mean_ci` / :func:`t_interval` -- the mean over units with its Student-t interval, clipped to the
  metric's range (a rate's interval stays in [0, 1], a count's above 0): a percentile bootstrap over a
  handful of seeds covers the mean less often than it claims (about 82 % for a nominal 95 % over 5 seeds,
  in simulation), the t-interval close to its level (``tests/test_experiments_stats.py`` measures both);
* :func:`paired_t`, :func:`finish_family` -- the paired t-test with its interval, the equivalence test
  (TOST) and the minimum detectable effect (:func:`mde`) of a family of comparisons after Holm;
* :func:`compare` -- ``a`` against ``b``: the mean difference with a bootstrap interval, and the paired t and
  Wilcoxon signed-rank tests (paired units: same seeds and maps) or Welch's and the Mann-Whitney U test.
  A test that is undefined (fewer than two units, zero spread of the differences) gives NaN, never 0.
* :func:`holm` / :func:`adjust` -- Holm's step-down correction for multiple tests over a *family* of
  comparisons (a study's summary: every test it computes), written into each row as ``p_holm`` beside the
  raw ``p``, with the family's size.
* :func:`decision` -- the reading of a comparison: a direction only where the Holm-adjusted p (the raw p
  for a row outside any family) is below :data:`ALPHA` and there are at least :data:`MIN_UNITS` units;
  otherwise "no detectable difference" or "too few units"; a smoke run (``smoke`` in the row) gets no
  reading at all.

Why rates get a bootstrap interval over seeds rather than a Wilson interval over robot-episodes: the
robot-episodes of one seed share its map, its learner and each other's company (every robot is an
obstacle to the others), so they are not independent trials and a binomial interval over their pooled
count would be too narrow. The seed is the independent unit; the bootstrap over seeds keeps a rate in
[0, 1] as Wilson's interval would.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats as sps

LEVEL = 0.95
ALPHA = 0.05
MIN_UNITS = 5  # no verdict from fewer seeds than this
N_RESAMPLES = 9999
_BOOT_SEED = 20060101  # fixed: a report's intervals are a function of its tables

DECISIONS = ("higher", "lower", "no detectable difference", "too few units", "no data", "smoke run")
CORRECTION = "Holm"


def finite(values: Iterable[float | None]) -> np.ndarray:
    """The finite values as a float array (``None`` and NaN dropped)."""
    return np.asarray([float(v) for v in values if v is not None and np.isfinite(float(v))], float)


def _bootstrap(samples: tuple[np.ndarray, ...], statistic, paired: bool, level: float) -> tuple[float, float]:
    res = sps.bootstrap(samples, statistic, n_resamples=N_RESAMPLES, paired=paired, vectorized=True,
                          confidence_level=level, method="percentile", rng=np.random.default_rng(_BOOT_SEED))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def mean_ci(values: Iterable[float | None], level: float = LEVEL,
            bounds: tuple[float, float] = (-math.inf, math.inf)) -> tuple[float, float, float, int]:
    """``(mean, low, high, n)`` over the ``n`` finite ``values`` (one per unit): the Student-t interval,
    clipped to ``bounds`` (the metric's range; :func:`t_interval`). One unit gives NaN bounds (no interval
    from one seed), none gives NaN throughout; equal values give the zero-width interval ``(m, m)``."""
    return t_interval(values, level, bounds)


def _diff_of_means(a, b, axis=-1):
    return np.mean(a, axis=axis) - np.mean(b, axis=axis)


def compare(a: Sequence[float | None], b: Sequence[float | None], paired: bool = False,
            level: float = LEVEL) -> dict[str, float]:
    """``mean(a) - mean(b)`` with its interval (paired: the t-interval of the differences; unpaired: a
    percentile bootstrap) and two-sided tests.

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


def _paired_t_p(d: np.ndarray) -> float:
    """The paired t-test's two-sided p of the differences ``d`` (spread > 0), computed from the mean and the
    standard deviation as ``scipy.stats.ttest_rel`` does, without its warning about nearly equal values
    (a tiny spread is a sure difference, not a numerical problem)."""
    n = len(d)
    t = float(d.mean()) / (float(d.std(ddof=1)) / math.sqrt(n))
    return float(2 * sps.t.sf(abs(t), n - 1))


def _welch_p(a: np.ndarray, b: np.ndarray) -> float:
    """Welch's t-test's two-sided p (``scipy.stats.ttest_ind(equal_var=False)``), computed directly."""
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    t = float(a.mean() - b.mean()) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return float(2 * sps.t.sf(abs(t), df))


def _paired(a: np.ndarray, b: np.ndarray, level: float) -> dict[str, float]:
    d = a - b
    res: dict[str, float] = {}
    if len(d) < 2:
        return res
    res["sd"] = float(d.std(ddof=1))  # of the differences: what the minimum detectable effect needs
    if np.all(d == d[0]):
        res["diff_lo"] = res["diff_hi"] = float(d[0])  # no spread: the t-test is undefined (NaN), not p = 0
    else:
        _, res["diff_lo"], res["diff_hi"], _ = t_interval(d, level)
        res["paired_p"] = _paired_t_p(d)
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
        res["welch_p"] = _welch_p(a, b)
    res["mannwhitney_p"] = float(sps.mannwhitneyu(a, b, alternative="two-sided").pvalue)
    return res


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the input order: the ``i``-th smallest of the ``m`` finite
    p-values becomes ``max_{j <= i} min(1, (m - j + 1) p_(j))``. NaN stays NaN and does not count in ``m``
    (an undefined test is no test). Rejecting where the adjusted p is below alpha keeps the family-wise
    error rate at alpha, whatever the dependence between the tests."""
    p = np.asarray([math.nan if v is None else float(v) for v in pvalues], float)
    out = np.full(len(p), math.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = len(idx)
    running = 0.0
    for rank, i in enumerate(idx[np.argsort(p[idx], kind="stable")]):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out.tolist()


def adjust(rows: Sequence[dict], family: str, smoke: bool = False) -> list[dict]:
    """Holm over ``rows`` (one family of :func:`compare` results, each with its primary ``p``): sets
    ``p_holm``, ``family`` (its name), ``family_size`` (the finite p-values in it), ``smoke``, the minimum
    detectable effect of a paired row (``mde``: 80 % power at the family's most stringent Holm level), then
    ``decision`` and ``verdict``; returns ``rows``. A smoke run's rows get no decision."""
    adjusted = holm([r.get("p", math.nan) for r in rows])
    size = sum(np.isfinite(v) for v in adjusted)
    for r, q in zip(rows, adjusted):
        r.update({"p_holm": q, "family": family, "family_size": size, "smoke": bool(smoke),
                  "mde": mde(r.get("sd", math.nan), int(r.get("n", 0)), ALPHA / max(size, 1))})
        r["decision"] = decision(r)
        r["verdict"] = verdict(r)
    return list(rows)


def decision(test: Mapping[str, float], alpha: float = ALPHA, min_units: int = MIN_UNITS) -> str:
    """One of :data:`DECISIONS` for a :func:`compare` result: ``higher`` / ``lower`` (``a`` than ``b``)
    only when the p-value (Holm-adjusted, ``p_holm``, where the row has one) is below ``alpha`` over at
    least ``min_units`` units; ``smoke run`` for a row of a smoke run."""
    diff = test.get("diff", math.nan)
    if test.get("smoke"):
        return "smoke run"
    if not np.isfinite(diff):
        return "no data"
    if test.get("n", 0) < min_units:
        return "too few units"
    p = test.get("p_holm", test.get("p", math.nan))
    if not (np.isfinite(p) and p < alpha):
        return "no detectable difference"
    return "higher" if diff > 0 else "lower"


def verdict(test: Mapping[str, float], alpha: float = ALPHA, min_units: int = MIN_UNITS) -> str:
    """A short plain-words reading of :func:`compare`'s result for a table cell."""
    d = decision(test, alpha, min_units)
    diff = test.get("diff", math.nan)
    if d in ("no data", "smoke run"):
        return "no verdict (smoke run)" if d == "smoke run" else "no data"
    if d == "too few units":
        return f"difference {diff:+.3g}; no verdict from {int(test.get('n', 0))} unit(s) (< {min_units})"
    ptext = p_text(test)
    if d == "no detectable difference":
        return f"no detectable difference ({diff:+.3g}, {ptext})"
    return f"{d} by {abs(diff):.3g} ({ptext})"


def p_text(test: Mapping[str, float]) -> str:
    """``"paired t p = 0.012, Holm p = 0.048 (family of 12); Wilcoxon p = 0.062"``: the primary test's p,
    its Holm-adjusted p where the row has one, and the rank test's p beside it where it is not primary."""
    def fmt(p: float) -> str:
        return f"{p:.2g}" if np.isfinite(p) else "undefined"

    p = test.get("p", math.nan)
    name = test.get("test")
    if not name:
        return "no test (fewer than 2 units)" if test.get("n", 0) < 2 else "no test (the differences have no spread)"
    parts = [f"{name} p = {fmt(p)}"]
    if "p_holm" in test:
        parts[0] += f", Holm p = {fmt(test['p_holm'])} (family of {int(test.get('family_size', 0))})"
    for key, label in (("wilcoxon_p", "Wilcoxon"), ("mannwhitney_p", "Mann-Whitney")):
        if key in test and not name.startswith(label):
            parts.append(f"{label} p = {fmt(test.get(key, math.nan))}")
    return "; ".join(parts)


# ---------------------------------------------------------------------------------------- t-based, with power
POWER = 0.8
MARGIN = 0.05  # the equivalence margin of rates and areas (completion, AUC): +-0.05


def t_interval(values: Iterable[float | None], level: float = LEVEL,
               bounds: tuple[float, float] = (-math.inf, math.inf)) -> tuple[float, float, float, int]:
    """``(mean, low, high, n)``: the Student-t interval of the mean over the ``n`` finite ``values`` (one per
    unit), clipped to ``bounds`` (the metric's range: a rate's interval never leaves [0, 1]). One unit
    gives NaN bounds; equal values give the zero-width interval."""
    x = finite(values)
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(x.mean())
    if n == 1:
        return m, math.nan, math.nan, 1
    half = float(sps.t.ppf(0.5 + level / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return m, max(bounds[0], m - half), min(bounds[1], m + half), n


def mde(sd: float, n: int, alpha: float = ALPHA, power: float = POWER) -> float:
    """The smallest true mean difference a two-sided paired t-test at level ``alpha`` over ``n`` units with
    differences of standard deviation ``sd`` detects with probability ``power`` (the usual approximation
    ``(t_{1 - alpha/2} + t_{power}) sd / sqrt(n)`` with ``n - 1`` degrees of freedom); NaN below 2 units or
    without spread (the test is undefined there)."""
    if n < 2 or not np.isfinite(sd) or sd <= 0:  # no spread: no test, nothing it could detect
        return math.nan
    return float((sps.t.ppf(1 - alpha / 2, n - 1) + sps.t.ppf(power, n - 1)) * sd / math.sqrt(n))


def seeds_for(sd: float, effect: float, alpha: float = ALPHA, power: float = POWER, most: int = 10_000) -> int:
    """The fewest units at which :func:`mde` falls to ``effect`` (``most`` when it never does)."""
    if not (np.isfinite(sd) and sd >= 0 and effect > 0):
        return most
    for n in range(2, most):
        if mde(sd, n, alpha, power) <= effect:
            return n
    return most


def paired_t(a: Sequence[float | None], b: Sequence[float | None], level: float = LEVEL,
             bounds: tuple[float, float] = (-math.inf, math.inf), margin: float | None = None) -> dict[str, Any]:
    """``mean(a - b)`` over the units where both are finite: the t-interval (clipped to ``bounds``, the
    range a difference can take), the paired t-test's p (``p``), the Wilcoxon signed-rank p beside it, the
    standard deviation of the differences (``sd``, what :func:`mde` needs) and, with ``margin``, the
    equivalence test (TOST: two one-sided t-tests against ``-margin`` and ``+margin``; ``tost_p`` is the
    larger p). Undefined tests give NaN, never 0; ``diffs`` keeps the differences (to find duplicate tests)."""
    a_ = np.asarray([math.nan if v is None else float(v) for v in a], float)
    b_ = np.asarray([math.nan if v is None else float(v) for v in b], float)
    if len(a_) != len(b_):
        raise ValueError(f"paired comparison needs equal lengths, got {len(a_)} and {len(b_)}")
    keep = np.isfinite(a_) & np.isfinite(b_)
    d = a_[keep] - b_[keep]
    n = len(d)
    out: dict[str, Any] = {"n": n, "diff": math.nan, "diff_lo": math.nan, "diff_hi": math.nan, "sd": math.nan,
                           "p": math.nan, "wilcoxon_p": math.nan, "tost_p": math.nan, "margin": margin,
                           "test": "paired t" if n >= 2 else "", "diffs": d.tolist()}
    if n == 0:
        return out
    out["diff"], out["diff_lo"], out["diff_hi"], _ = t_interval(d, level, bounds)
    if n < 2:
        return out
    sd = float(d.std(ddof=1))
    out["sd"] = sd
    if sd > 0:
        t = float(d.mean()) / (sd / math.sqrt(n))
        out["p"] = float(2 * sps.t.sf(abs(t), n - 1))
        if margin is not None:
            se = sd / math.sqrt(n)
            p_low = float(sps.t.sf((d.mean() + margin) / se, n - 1))  # H0: diff <= -margin
            p_high = float(sps.t.cdf((d.mean() - margin) / se, n - 1))  # H0: diff >= +margin
            out["tost_p"] = max(p_low, p_high)
    elif margin is not None:  # no spread: equivalent exactly when the one difference lies inside the margin
        out["tost_p"] = 0.0 if abs(d[0]) < margin else 1.0
    if np.any(d != 0):
        out["wilcoxon_p"] = float(sps.wilcoxon(d).pvalue)
    return out


def drop_duplicates(rows: Sequence[dict]) -> list[dict]:
    """``rows`` with a test that repeats an earlier one exactly (same units, same differences) marked
    ``duplicate_of`` (its index) and given no p of its own, so that Holm's family counts it once."""
    seen: dict[tuple, int] = {}
    for i, r in enumerate(rows):
        key = tuple(np.round(r.get("diffs", []), 12).tolist())
        if key and key in seen and np.isfinite(r.get("p", math.nan)):
            r["duplicate_of"] = seen[key]
            r["p_own"], r["p"] = r["p"], math.nan
        elif key:
            seen.setdefault(key, i)
    return list(rows)


def finish_family(rows: Sequence[dict], family: str, alpha: float = ALPHA, power: float = POWER,
                  smoke: bool = False) -> list[dict]:
    """Holm over the family (duplicates counted once, :func:`drop_duplicates`), then per row: ``p_holm``,
    ``tost_holm`` (Holm over the equivalence tests of the family), the minimum detectable effect at the
    family's most stringent level (``mde``: ``alpha / m`` for ``m`` tests, Holm's first step) and the
    ``verdict``: ``higher`` / ``lower`` (``p_holm`` < alpha), ``equivalent`` (``tost_holm`` < alpha: the
    difference lies within the margin), else ``inconclusive``; ``too few units`` below :data:`MIN_UNITS`,
    ``smoke run`` for a smoke run."""
    rows = drop_duplicates(rows)
    adjusted = holm([r.get("p", math.nan) for r in rows])
    tost = holm([r.get("tost_p", math.nan) for r in rows])
    m = sum(np.isfinite(v) for v in adjusted)
    for r, q, e in zip(rows, adjusted, tost):
        dup = r.get("duplicate_of")
        if dup is not None:
            q, e = adjusted[dup], tost[dup]
        r.update({"p_holm": q, "tost_holm": e, "family": family, "family_size": m, "smoke": bool(smoke),
                  "mde": mde(r.get("sd", math.nan), int(r.get("n", 0)), alpha / max(m, 1), power)})
        r["decision"] = _family_decision(r, alpha)
    return list(rows)


def _family_decision(r: Mapping[str, Any], alpha: float) -> str:
    if r.get("smoke"):
        return "smoke run"
    if not np.isfinite(r.get("diff", math.nan)):
        return "no data"
    if r.get("n", 0) < MIN_UNITS:
        return "too few units"
    if np.isfinite(r.get("p_holm", math.nan)) and r["p_holm"] < alpha:
        return "higher" if r["diff"] > 0 else "lower"
    if np.isfinite(r.get("tost_holm", math.nan)) and r["tost_holm"] < alpha:
        return "equivalent"
    return "inconclusive"
