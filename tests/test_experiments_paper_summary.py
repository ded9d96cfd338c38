"""Tests of experiments.paper.summary: claims are verdicts only from significant tests over enough seeds."""

from __future__ import annotations

import math

from experiments.paper.summary import claim


def test_claim_verdicts():
    def t(diff, p, n=5):
        return {"diff": diff, "p": p, "n": n}

    assert claim(t(-3.0, 0.01), "lower") == "reproduced"
    assert claim(t(3.0, 0.01), "lower").startswith("contradicted")
    assert claim(t(-3.0, 0.2), "lower") == "not reproduced (no detectable difference)"
    assert claim(t(3.0, 0.2), "lower") == "not reproduced (no detectable difference)"
    assert claim(t(-3.0, 0.001, n=3), "lower").startswith("no verdict (3 units")
    assert claim(t(math.nan, math.nan), "lower").startswith("untestable")
