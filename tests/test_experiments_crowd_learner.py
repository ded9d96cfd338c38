"""The crowd study's learner sections on hand-made rows: variants' base method, pooled diagnostics, phase one."""

from __future__ import annotations

import math

from experiments.crowd.learner import diagnostics_section, diagnostics_table, phase_one_table
from experiments.crowd.metrics import base_method

SETTING = {"scenario": "random", "density": 0.2, "n_agents": 8}


def test_base_method_strips_the_variant():
    assert base_method("layered:pqa+two_phase(frozen)") == "layered:pqa"
    assert base_method("layered:ra[shield=False]") == "layered:ra"
    assert base_method("apf") == "apf" and base_method("mappo:ckpt") == "mappo:ckpt"


def test_outcome_shares_are_pooled_over_seeds_at_the_last_point():
    rows = [  # seed 0: 3 timeouts, all under goal; seed 1: 1 timeout under static; an older point ignored
        {"method": "layered:pqa", **SETTING, "seed": 0, "point": 1, "phase": "eval", "timeouts": 9.0,
         "timeout_under_static": 1.0},
        {"method": "layered:pqa", **SETTING, "seed": 0, "point": 2, "phase": "eval", "timeouts": 3.0,
         "timeout_under_goal": 1.0, "switches_per_step": 0.2, "active_goal": 0.5, "active_static": 0.5},
        {"method": "layered:pqa", **SETTING, "seed": 1, "point": 2, "phase": "eval", "timeouts": 1.0,
         "timeout_under_static": 1.0, "switches_per_step": 0.4, "active_goal": 1.0},
    ]
    (row,) = diagnostics_table(rows)
    assert row["point"] == 2 and row["seeds"] == 2 and row["timeouts"] == 2.0
    assert math.isclose(row["timeout_under_goal"], 0.75) and math.isclose(row["timeout_under_static"], 0.25)
    assert math.isclose(row["switches_per_step"], 0.3)
    text = "\n".join(diagnostics_section([row]))
    assert "| 25 % / 0 % / 75 % | 0.300 | 2.0 | 25 % / 0 % / 75 % |" in text  # driving; timeouts under
    assert sum(line.startswith("|---") for line in text.splitlines()) == 1


def test_phase_one_table_reads_first_and_last_fifth():
    rows = [{"method": "layered:pqa+two_phase", **SETTING, "seed": s, "subtask": "static", "period": p,
             "agent_steps": 10, "completion": float(p >= 5)} for s in (0, 1) for p in range(10)]
    (row,) = phase_one_table(rows)
    assert row["periods"] == 10 and row["agent_steps"] == 100
    assert row["completion_first"] == 0.0 and row["completion_last"] == 1.0
