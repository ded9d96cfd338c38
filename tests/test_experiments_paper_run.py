"""Tests of experiments.paper.run: one run's rows, and a pure function of its spec."""

from __future__ import annotations

from experiments import files
from experiments.paper.run import PERIOD_FIELDS, run_paper
from experiments.paper.spec import PaperSpec


def test_run_rows_and_determinism():
    spec = PaperSpec("pqa", 0.1, 0, 0, periods=3, max_steps=80, first_distance=40.0, final_distance=80.0,
                     eval_max_steps=80, eval_every=2, eval_episodes=2)
    a, b = run_paper(spec), run_paper(spec)
    assert files.json_ready(a) == files.json_ready(b)
    rows = a["tables"]["periods"]
    assert [r["period"] for r in rows] == [0, 1, 2] and set(PERIOD_FIELDS) <= set(rows[0])
    phase_one = a["tables"]["phase_one"]  # two-phase training by default: goal approach, then static avoidance
    assert [r["subtask"] for r in phase_one] == ["goal"] * 50 + ["static"] * 50
    first = sum(r["agent_steps"] for r in phase_one)
    assert rows[-1]["cum_steps"] == first + sum(r["steps"] for r in rows) == a["train_steps"]
    evals = a["tables"]["eval"]
    assert [(r["period"], r["episode"]) for r in evals] == [(0, 0), (0, 1), (2, 0), (2, 1), (3, 0), (3, 1)]
    assert {r["start_distance"] for r in evals} == {80.0} and len(a["path"]) >= 2


def test_the_arms_are_real():
    base = {"periods": 4, "max_steps": 80, "final_distance": 80.0, "eval_max_steps": 60, "eval_every": 4}
    online = run_paper(PaperSpec("pqa", 0.1, 0, 0, training="online", phase_one_periods=0, **base))
    assert "phase_one" not in online["tables"] and online["tables"]["periods"][-1]["cum_steps"] == online["train_steps"]
    layouts = {lay: run_paper(PaperSpec("pqa", 0.1, 0, 0, sensor_layout=lay, phase_one_periods=3, **base))
               for lay in ("paper", "front")}
    assert layouts["paper"]["tables"]["periods"] != layouts["front"]["tables"]["periods"]


def test_evaluation_does_not_change_training():
    base = {"periods": 20, "max_steps": 100, "final_distance": 100.0, "eval_max_steps": 60}
    a = run_paper(PaperSpec("pqa", 0.1, 0, 0, eval_every=5, **base))
    b = run_paper(PaperSpec("pqa", 0.1, 0, 0, eval_every=20, **base))
    assert files.json_ready(a["tables"]["periods"]) == files.json_ready(b["tables"]["periods"])
    assert [r for r in a["tables"]["eval"] if r["period"] in (0, 20)] == b["tables"]["eval"]
