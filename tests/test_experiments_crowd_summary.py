"""Tests of experiments.crowd.summary: the verdict sentences follow the test, never the bare difference."""

from __future__ import annotations

import math

from experiments.crowd.summary import comparison_sentence


def _t(diff, p, n=5, **kw):
    return {"n": n, "diff": diff, "diff_lo": diff - 0.1, "diff_hi": diff + 0.1, "p": p, "paired_p": p,
            "wilcoxon_p": p, "test": "paired t", **kw}


def test_better_or_worse_only_when_significant_over_enough_seeds():
    assert "PQA is better than RA" in comparison_sentence(_t(0.2, 0.01), "completion", "PQA", "RA")
    assert "PQA is worse than RA" in comparison_sentence(_t(0.2, 0.01), "contacts_robot", "PQA", "RA")
    s = comparison_sentence(_t(0.2, 0.3), "completion", "PQA", "RA")
    assert "no detectable difference between PQA and RA" in s and "better" not in s
    s = comparison_sentence(_t(0.2, 0.001, n=2), "completion", "PQA", "RA")
    assert s.startswith("completion rate: no verdict from 2 seeds") and "better" not in s
    assert comparison_sentence(_t(math.nan, math.nan), "completion", "PQA", "RA").endswith("no data")
    assert comparison_sentence({}, "completion", "PQA", "RA").endswith("not compared")
    assert "PQA is higher than RA" in comparison_sentence(_t(0.2, 0.01), "met_rate", "PQA", "RA")


def test_the_verdict_follows_the_holm_adjusted_p_and_a_smoke_run_gets_none():
    s = comparison_sentence(_t(0.2, 0.01, p_holm=0.2, family_size=20), "completion", "PQA", "RA")
    assert "no detectable difference" in s and "paired t p = 0.01, Holm p = 0.2 (family of 20)" in s
    assert "Wilcoxon p = 0.01" in s
    s = comparison_sentence(_t(0.2, 0.001, smoke=True), "completion", "PQA", "RA")
    assert s.startswith("completion rate: no verdict (smoke run)") and "better" not in s
    s = comparison_sentence(_t(0.2, 0.3, n=3, seeds=5), "steps_to_goal", "PQA", "RA")
    assert "over 3 seeds of 5 (the others undefined for one of the two)" in s
    s = comparison_sentence(_t(-4.0, 0.001, tasks=37), "steps_both_arrived", "PQA", "RA")
    assert "37 robot-tasks both arrived on" in s and "PQA is better than RA" in s


def _result(method, n, contacts, sep, met):
    row = {"method": method, "scenario": "circle_swap", "density": 0.0, "n_agents": n, "completion": 0.9}
    for m, v in (("contacts_robot", contacts), ("min_separation", sep), ("met_rate", met), ("completion", 0.9)):
        row.update({m: v, f"{m}_lo": v, f"{m}_hi": v})
    return row


def test_encounters_report_the_share_of_robots_that_met_another():
    from experiments.crowd.summary import encounters

    text = "\n".join(encounters([_result("layered:pqa", 8, 0.1, 12.0, 0.75)], 80.0, 10))
    assert "neighbour-sensing range (80 units" in text and "| layered:pqa | 0.75 [0.75, 0.75] |" in text


def test_dynamic_avoidance_sweep_tables_contacts_and_separation_against_robot_count():
    from experiments.crowd.summary import congestion

    results = [_result(m, n, c * n, 20.0 - n / 4, 1.0 if n > 1 else 0.0)
               for m, c in (("layered:pqa", 0.01), ("layered:ra", 0.02)) for n in (1, 2, 4, 8)]
    results[0].update(min_separation=math.nan, min_separation_lo=math.nan, min_separation_hi=math.nan)
    text = "\n".join(congestion(results, dynamic_avoidance=True, eval_episodes=10))
    assert text.startswith("## Dynamic avoidance: robot-robot contacts and separation against robot count")
    assert "| 8 | layered:ra | 0.16 [0.16, 0.16] | 18 [18, 18] |" in text
    assert "- layered:pqa: robot contacts per robot 0.01 -> 0.02 -> 0.04 -> 0.08 for 1, 2, 4, 8 robots" in text
    assert "min separation 19.5 -> 19 -> 18 for 2, 4, 8 robots (Spearman rho = -1.00)" in text
    assert "one agent count" in "\n".join(congestion(results[:1], dynamic_avoidance=False, eval_episodes=10))


def test_experience_section_compares_deep_policies_with_the_layered_learner_at_equal_steps_and_time():
    from argparse import Namespace

    from experiments.crowd.summary import experience

    def row(method, point, steps, seconds, completion):
        return {"method": method, "scenario": "random", "density": 0.1, "n_agents": 2, "point": point,
                "agent_steps": steps, "train_seconds": seconds, "completion": completion,
                "completion_lo": math.nan, "completion_hi": math.nan}

    args = Namespace(train_steps=300, train_worlds=2, eval_every_steps=100, train_periods=4)
    layered = [row("layered:pqa", k, 200 * k, 1.0 * k, 0.1 * k) for k in range(5)]  # 0..800 steps, 0..4 s
    assert experience(layered, args) == []  # no deep policy ran: no section
    deep = [row("mappo", k, 100 * k, 2.0 * k, 0.3) for k in range(4)]  # ends at 300 steps, 6 s
    text = "\n".join(experience(layered + deep, args))
    assert "## Experience and time" in text and "300 agent-steps per run on 2 worlds" in text
    # at equal experience (300 steps) PQA's nearest evaluation is 200 or 400 steps (0.1 or 0.2; the first
    # nearest wins: 200); at equal time (6 s) its nearest is its last, 4 s (0.4)
    assert "| mappo | 300 | 6 | 0.3 [n/a] | layered:pqa 0.1 | layered:pqa 0.4 |" in text
