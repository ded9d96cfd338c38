"""Tests of experiments.paper.run: one run's rows, and a pure function of its spec."""

from __future__ import annotations

from experiments import runner
from experiments.paper.run import PERIOD_FIELDS, run_paper
from experiments.paper.spec import PaperSpec


def test_run_rows_and_determinism():
    spec = PaperSpec("pqa", 0.1, 0, 0, periods=3, max_steps=80, first_distance=40.0, final_distance=80.0,
                     eval_max_steps=80)
    a, b = run_paper(spec), run_paper(spec)
    assert runner.json_ready(a) == runner.json_ready(b)
    rows = a["tables"]["periods"]
    assert [r["period"] for r in rows] == [0, 1, 2] and set(PERIOD_FIELDS) <= set(rows[0])
    assert rows[-1]["cum_steps"] == sum(r["steps"] for r in rows) == a["train_steps"]
    assert len(a["tables"]["eval"]) == 1 and len(a["path"]) >= 2
