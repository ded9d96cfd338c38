"""Tests of experiments.paper: specs, curriculum, seeds, CLI errors and a --quick smoke run."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from experiments import paper
from experiments.runner import run_key

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "experiments.paper", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_curriculum_grows_then_holds():
    spec = paper.PaperSpec("pqa", 0.1, 0, 0, periods=10, first_distance=40.0, final_distance=300.0, ramp=0.5)
    d = [spec.distance(p) for p in range(10)]
    assert d[0] == 40.0 and d[4] == 300.0 and d[-1] == 300.0
    assert all(a < b for a, b in zip(d[:5], d[1:5]))


def test_spec_validation_names_the_field():
    with pytest.raises(ValueError, match="density"):
        paper.PaperSpec("pqa", 0.9, 0, 0)
    with pytest.raises(ValueError, match="strategy"):
        paper.PaperSpec("nope", 0.1, 0, 0)
    with pytest.raises(ValueError, match="first_distance"):
        paper.PaperSpec("pqa", 0.1, 0, 0, first_distance=400.0, final_distance=300.0)


def test_seeds_are_shared_across_strategies_not_tasks():
    a, b = paper.PaperSpec("pqa", 0.1, 1, 2), paper.PaperSpec("ra", 0.1, 1, 2)
    assert paper.task_seeds(a) == paper.task_seeds(b) and run_key(a) != run_key(b)
    other = paper.task_seeds(paper.PaperSpec("pqa", 0.1, 1, 3))
    assert other["map"] == paper.task_seeds(a)["map"] and other["goal"] != paper.task_seeds(a)["goal"]


@pytest.mark.parametrize("flags,message", [
    (["--densities", "0.9"], "density"), (["--strategies", "pqa,bogus"], "strategy"),
    (["--seeds", "0"], "must lie in"), (["--frobnicate"], "unrecognized"),
])
def test_bad_flags_exit_with_a_clear_message(tmp_path, flags, message):
    res = _cli(*flags, cwd=tmp_path)
    assert res.returncode == 2 and message in res.stderr


@pytest.mark.slow
def test_quick_run_writes_well_formed_outputs(tmp_path):
    out = tmp_path / "paper"
    res = _cli("--quick", "--workers", "1", "--no-progress", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert str(out / "summary.md") in res.stdout
    q = paper.QUICK
    n_runs = len(paper.DEFAULT_STRATEGIES) * len(paper.DEFAULT_DENSITIES) * q["seeds"] * q["start_points"]
    assert len(list((out / "runs").glob("*.json"))) == n_runs
    with open(out / "periods.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == n_runs * q["periods"]
    assert {"strategy", "density", "start_point", "seed", "period", "steps", "outcome"} <= set(rows[0])
    assert {r["outcome"] for r in rows} <= {"goal", "collision", "timeout"}
    assert all(0 < int(r["steps"]) <= q["max_steps"] for r in rows)
    assert {r["strategy"] for r in rows} == set(paper.DEFAULT_STRATEGIES)
    for name in ("eval.csv", "per_seed.csv", "per_task.csv", "results.csv", "tests.csv"):
        assert (out / name).stat().st_size > 0
    for name in ("fig5_steps.png", "fig6_completion.png", "fig6_completion_curve.png", "learning_curves.png",
                 "fig7_trajectory.png"):
        with Image.open(out / name) as im:
            assert im.format == "PNG"
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["experiment"] == "paper" and cfg["packages"]["pymunk"] and "commit" in cfg["git"]
    assert len(cfg["runs"]) == n_runs and "0.1" in cfg["env_config"]
    summary = (out / "summary.md").read_text()
    assert "## Verdict" in summary and "PQA completes the task more often than RA" in summary
    assert not list(out.rglob("*.tmp"))
