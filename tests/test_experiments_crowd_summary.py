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


def _result(method, n, contacts, sep, met):
    row = {"method": method, "scenario": "circle_swap", "density": 0.0, "n_agents": n, "completion": 0.9}
    for m, v in (("contacts_robot", contacts), ("min_separation", sep), ("met_rate", met), ("completion", 0.9)):
        row.update({m: v, f"{m}_lo": v, f"{m}_hi": v})
    return row


def test_encounters_report_the_share_of_robots_that_met_another():
    from experiments.crowd.summary import encounters

    text = "\n".join(encounters([_result("layered:pqa", 8, 0.1, 12.0, 0.75)], 80.0))
    assert "neighbour-sensing range (80 units" in text and "| layered:pqa | 0.75 [0.75, 0.75] |" in text


def test_dynamic_avoidance_sweep_tables_contacts_and_separation_against_robot_count():
    from experiments.crowd.summary import congestion

    results = [_result(m, n, c * n, 20.0 - n / 4, 1.0 if n > 1 else 0.0)
               for m, c in (("layered:pqa", 0.01), ("layered:ra", 0.02)) for n in (1, 2, 4, 8)]
    results[0].update(min_separation=math.nan, min_separation_lo=math.nan, min_separation_hi=math.nan)
    text = "\n".join(congestion(results, dynamic_avoidance=True))
    assert text.startswith("## Dynamic avoidance: robot-robot contacts and separation against robot count")
    assert "| 8 | layered:ra | 0.16 [0.16, 0.16] | 18 [18, 18] |" in text
    assert "- layered:pqa: robot contacts per robot 0.01 -> 0.02 -> 0.04 -> 0.08 for 1, 2, 4, 8 robots" in text
    assert "min separation 19.5 -> 19 -> 18 for 2, 4, 8 robots (Spearman rho = -1.00)" in text
    assert "one agent count" in "\n".join(congestion(results[:1], dynamic_avoidance=False))
