"""Tests of experiments.stats on hand-made numbers with known answers: intervals inside the data's range,
paired tests over the same units, undefined tests as NaN, and no verdict from fewer than 5 units."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats as sps

from experiments import stats


def test_mean_ci_is_the_t_interval_clipped_to_the_metrics_range():
    x = [0.0, 0.1, 0.9, 1.0, 1.0]
    m, lo, hi, n = stats.mean_ci(x, bounds=(0.0, 1.0))
    t_lo, t_hi = sps.t.interval(0.95, 4, loc=np.mean(x), scale=sps.sem(x))
    assert n == 5 and m == pytest.approx(0.6)
    assert lo == pytest.approx(max(0.0, t_lo)) and hi == 1.0 < t_hi  # clipped: a rate's interval stays in [0, 1]
    assert stats.mean_ci(x)[2] == pytest.approx(t_hi)  # unbounded by default


@given(st.lists(st.floats(0, 1), min_size=2, max_size=12))
def test_a_clipped_interval_stays_in_the_range_and_holds_the_mean(xs):
    m, lo, hi, _ = stats.mean_ci(xs, bounds=(0.0, 1.0))
    assert 0.0 <= lo <= m + 1e-12 and m - 1e-12 <= hi <= 1.0


def _coverage(draw, true_mean, n, trials, interval) -> float:
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(trials):
        _, lo, hi, _ = interval(draw(rng, n))
        hits += lo <= true_mean <= hi
    return hits / trials


@pytest.mark.parametrize("n", [5, 24])
def test_t_intervals_cover_the_true_mean_at_their_level(n):
    """Coverage measured by simulation: per-seed completion rates (a seed's rate pools 16 correlated
    robot-episodes: beta-binomial), 2,000 simulated studies; the t-interval clipped to [0, 1] covers the true
    mean about 95 % of the time (within Monte-Carlo error), the percentile bootstrap of 5 seeds clearly less."""
    def rates(rng, k):
        p = rng.beta(8, 2, k)  # seeds differ in difficulty
        return rng.binomial(16, p) / 16

    cover = _coverage(rates, 0.8, n, 2000, lambda x: stats.t_interval(x, bounds=(0.0, 1.0)))
    assert 0.925 <= cover <= 0.97
    if n == 5:
        boot = _coverage(rates, 0.8, n, 400, lambda x: (0, *stats._bootstrap((x,), stats._mean, False, 0.95), 0))
        assert boot < cover - 0.03


def test_paired_t_gives_interval_tost_and_a_detectable_effect_that_matches_simulation():
    rng = np.random.default_rng(3)
    a = rng.normal(0.8, 0.05, 30)
    b = a - 0.01 + rng.normal(0, 0.03, 30)
    res = stats.paired_t(a, b, bounds=(-1.0, 1.0), margin=0.05)
    assert res["n"] == 30 and res["p"] == pytest.approx(sps.ttest_rel(a, b).pvalue)
    assert res["diff_lo"] < res["diff"] < res["diff_hi"] and res["tost_p"] < 0.05  # equivalent within 0.05
    assert stats.paired_t(a, b + 0.2, margin=0.05)["tost_p"] > 0.5
    # the MDE is the effect found with 80 % power: simulate tests at it
    sd, n, alpha = 0.04, 20, 0.05 / 14
    effect = stats.mde(sd, n, alpha)
    sims = np.random.default_rng(5).normal(effect, sd, (3000, n))
    power = np.mean(sps.ttest_1samp(sims, 0.0, axis=1).pvalue < alpha)
    assert 0.76 <= power <= 0.84
    assert stats.seeds_for(sd, effect, alpha) == n


def test_a_family_counts_a_repeated_test_once_and_reads_verdicts():
    rng = np.random.default_rng(1)
    d = rng.normal(0.3, 0.05, 8)
    same = stats.paired_t(d, np.zeros(8))
    small = stats.paired_t(np.zeros(8), np.array([0.01, -0.012, 0.004, -0.006, 0.015, -0.01, 0.0, 0.002]),
                           margin=0.05)
    rows = stats.finish_family([dict(same), dict(same), small], "toy")
    assert rows[1]["duplicate_of"] == 0 and rows[0]["family_size"] == 2
    assert rows[0]["p_holm"] == rows[1]["p_holm"] and rows[0]["decision"] == rows[1]["decision"] == "higher"
    assert rows[2]["decision"] == "equivalent"
    few = stats.finish_family([stats.paired_t(d[:3], np.zeros(3))], "toy")
    assert few[0]["decision"] == "too few units"


def test_mean_ci_edge_cases():
    assert stats.mean_ci([])[3] == 0 and math.isnan(stats.mean_ci([])[0])
    m, lo, hi, n = stats.mean_ci([2.0, float("nan"), None])
    assert (m, n) == (2.0, 1) and math.isnan(lo) and math.isnan(hi)
    assert stats.mean_ci([3.0, 3.0, 3.0]) == (3.0, 3.0, 3.0, 3)


def test_compare_detects_a_clear_paired_difference():
    rng = np.random.default_rng(0)
    a = rng.normal(10, 1, 12)
    b = a - 3 + rng.normal(0, 0.1, 12)
    res = stats.compare(a, b, paired=True)
    assert res["n"] == 12 and res["diff"] == pytest.approx(np.mean(a - b))
    assert res["p"] == res["paired_p"] == pytest.approx(sps.ttest_rel(a, b).pvalue)
    assert res["wilcoxon_p"] == pytest.approx(sps.wilcoxon(a, b).pvalue)
    assert res["diff_lo"] < res["diff"] < res["diff_hi"]
    assert stats.decision(res) == "higher" and stats.verdict(res).startswith("higher by")


def test_compare_pairs_only_units_both_have():
    res = stats.compare([1.0, None, 3.0, 4.0], [0.0, 5.0, float("nan"), 2.0], paired=True)
    assert res["n"] == 2 and res["diff"] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="equal lengths"):
        stats.compare([1.0], [1.0, 2.0], paired=True)


def test_identical_differences_give_no_p_value_and_no_verdict():
    # two seeds with the same difference: the t-test is undefined, not p = 0
    res = stats.compare([0.9, 0.8], [0.5, 0.4], paired=True)
    assert res["diff"] == pytest.approx(0.4) and math.isnan(res["paired_p"])
    assert res["test"] == "Wilcoxon signed-rank" and res["p"] == pytest.approx(0.5)  # exact: 2 / 2**2
    assert stats.decision(res) == "too few units" and "no verdict" in stats.verdict(res)
    res = stats.compare([1.0, 1.0], [1.0, 1.0], paired=True)
    assert res["diff"] == 0 and math.isnan(res["p"]) and res["test"] == ""


def test_no_verdict_from_fewer_than_five_units_even_when_significant():
    a = np.array([10.0, 11.0, 12.0, 13.0])
    res = stats.compare(a, a - np.array([5.0, 5.1, 4.9, 5.0]), paired=True)
    assert res["p"] < 0.001 and stats.decision(res) == "too few units"
    assert stats.decision(res, min_units=4) == "higher"


def test_not_significant_reads_as_no_detectable_difference():
    res = stats.compare([1.0, 2.0, 3.0, 4.0, 5.0], [1.1, 1.9, 3.2, 3.8, 5.1], paired=True)
    assert res["p"] > 0.05 and stats.decision(res) == "no detectable difference"
    assert stats.verdict(res).startswith("no detectable difference")
    assert stats.decision(stats.compare([], [])) == "no data"


def test_unpaired_compare_uses_welch_and_mann_whitney():
    a, b = [5.0, 6.0, 7.0, 8.0, 9.0], [1.0, 2.0, 2.5, 3.0, 4.0]
    res = stats.compare(a, b)
    assert res["p"] == res["welch_p"] == pytest.approx(sps.ttest_ind(a, b, equal_var=False).pvalue)
    assert res["mannwhitney_p"] == pytest.approx(sps.mannwhitneyu(a, b).pvalue)
    assert res["diff_lo"] <= 4.3 <= res["diff_hi"] and stats.decision(res) == "higher"


def test_holm_on_known_answers():
    # sorted 0.005, 0.01, 0.03, 0.04 -> 4 x 0.005, 3 x 0.01, 2 x 0.03, 1 x 0.04, then monotone: .02 .03 .06 .06
    assert stats.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    out = stats.holm([0.01, math.nan, 0.04])  # an undefined test is no test: m = 2
    assert out[0] == pytest.approx(0.02) and math.isnan(out[1]) and out[2] == pytest.approx(0.04)
    assert stats.holm([0.5, 0.6]) == [1.0, 1.0] and stats.holm([]) == []


def test_adjust_applies_holm_to_the_family_and_decides_on_the_adjusted_p():
    def row(p):
        return {"n": 5, "diff": 1.0, "p": p, "test": "paired t"}

    rows = stats.adjust([row(0.001), row(0.02)] + [row(0.5) for _ in range(8)] + [row(math.nan)], family="hand-made")
    assert all(r["family_size"] == 10 and r["family"] == "hand-made" for r in rows)  # the NaN test is no test
    assert rows[0]["p_holm"] == pytest.approx(0.01) and rows[0]["decision"] == "higher"
    # significant alone (0.02 < 0.05), not in a family of 10: 9 x 0.02 = 0.18
    assert rows[1]["p_holm"] == pytest.approx(0.18) and rows[1]["decision"] == "no detectable difference"
    assert "paired t p = 0.02, Holm p = 0.18 (family of 10)" in rows[1]["verdict"]
    assert math.isnan(rows[-1]["p_holm"]) and rows[-1]["decision"] == "no detectable difference"


def test_no_verdict_from_two_seeds_or_from_a_smoke_run():
    two = stats.adjust([stats.compare([1.0, 2.0], [0.0, 0.5], paired=True)], family="f")[0]
    assert two["decision"] == "too few units" and "no verdict from 2 unit(s)" in two["verdict"]
    a = np.arange(8.0)
    smoke = stats.adjust([stats.compare(a + 3, a + np.linspace(0, 0.1, 8), paired=True)], family="f", smoke=True)[0]
    assert smoke["p"] < 1e-6 and smoke["decision"] == "smoke run" and smoke["verdict"] == "no verdict (smoke run)"


def test_p_text_reports_wilcoxon_beside_the_paired_t():
    res = stats.compare([1.0, 2.0, 3.5, 4.0, 6.0], [0.5, 1.0, 2.0, 3.9, 4.0], paired=True)
    text = stats.p_text(res)
    assert text.startswith(f"paired t p = {res['paired_p']:.2g}") and f"Wilcoxon p = {res['wilcoxon_p']:.2g}" in text
    assert stats.p_text(stats.compare([1.0], [0.0], paired=True)) == "no test (fewer than 2 units)"
