"""Tiny-budget smoke runs of ``python -m experiments.bench`` and ``experiments.bench_memory``: every table
row is measured (no ``nan`` where the MPE2 peer belongs), and a missing peer stops the run loudly."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(ROOT))


def _rows(text: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in text.splitlines()
            if re.match(r"^\| \d", line)]


def test_bench_runs_with_a_tiny_budget_and_measures_the_peer():
    pytest.importorskip("mpe2")
    res = subprocess.run([sys.executable, "-m", "experiments.bench", "--agents", "4", "--repeats", "1", "--seconds",
                          "0.05", "--rule-steps", "100", "--learner-steps", "20"], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "peer: mpe2.simple_spread_v" in res.stdout
    steady, rules, learner = _rows(res.stdout)
    ours, peer, ratio = (float(x.replace(",", "").rstrip("x")) for x in steady[1:4])
    assert ours > 0 and peer > 0 and math.isclose(ratio, ours / peer, rel_tol=0.06)
    assert float(rules[1].replace(",", "")) > 0 and rules[2] != "nanx"
    assert float(learner[1]) > 0


def test_bench_fails_loudly_without_its_peer(monkeypatch, capsys):
    from experiments import bench

    monkeypatch.setitem(sys.modules, "mpe2", None)  # "import mpe2" now raises ImportError
    with pytest.raises(SystemExit, match="MPE2 peer cannot be imported"):
        bench.main(["--agents", "2", "--repeats", "1", "--seconds", "0.01"])
    assert "agent-steps/s" not in capsys.readouterr().out  # stopped before measuring anything


def test_bench_memory_runs_with_a_tiny_budget():
    res = subprocess.run([sys.executable, "-m", "experiments.bench_memory", "--agents", "2", "--agent-steps", "4000",
                          "--resets", "20", "--new-map-resets", "10"], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    rows = [line for line in res.stdout.splitlines() if line.startswith("| ")]
    assert len(rows) == 3 and "per 100k agent-steps" in rows[0] and all("MB" in r for r in rows)
