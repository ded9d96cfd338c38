"""Tests of experiments.crowd.summary: the verdict sentences follow the test, never the bare difference."""

from __future__ import annotations

import math

from experiments.crowd.summary import comparison_sentence


def _t(diff, p, n=5):
    return {"n": n, "diff": diff, "diff_lo": diff - 0.1, "diff_hi": diff + 0.1, "p": p, "paired_p": p,
            "wilcoxon_p": p}


def test_better_or_worse_only_when_significant_over_enough_seeds():
    assert "PQA is better than RA" in comparison_sentence(_t(0.2, 0.01), "completion", "PQA", "RA")
    assert "PQA is worse than RA" in comparison_sentence(_t(0.2, 0.01), "contacts_robot", "PQA", "RA")
    s = comparison_sentence(_t(0.2, 0.3), "completion", "PQA", "RA")
    assert "no detectable difference between PQA and RA" in s and "better" not in s
    s = comparison_sentence(_t(0.2, 0.001, n=2), "completion", "PQA", "RA")
    assert s.startswith("completion rate: no verdict from 2 seed(s)") and "better" not in s
    assert comparison_sentence(_t(math.nan, math.nan), "completion", "PQA", "RA").endswith("no data")
    assert comparison_sentence({}, "completion", "PQA", "RA").endswith("not compared")
    assert "PQA is higher than RA" in comparison_sentence(_t(0.2, 0.01), "met_rate", "PQA", "RA")
