"""Tests of ``python -m experiments.paper``: a quick run writes well-formed tables, figures and summary."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import pytest
from PIL import Image

from experiments.paper.args import ARM_STRATEGIES, DEFAULT_ARMS, DEFAULT_DENSITIES, DEFAULT_STRATEGIES, QUICK


@pytest.mark.slow
def test_quick_run_writes_well_formed_outputs(tmp_path):
    out = tmp_path / "paper"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-m", "experiments.paper", "--quick", "--workers", "1", "--no-progress",
                          "--out", str(out)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert str(out / "summary.md") in res.stdout
    q = QUICK
    n_arms = len(DEFAULT_STRATEGIES) + sum(len(ARM_STRATEGIES[a]) for a in DEFAULT_ARMS)  # default arm + arms
    n_runs = n_arms * len(DEFAULT_DENSITIES) * q["seeds"] * q["start_points"]
    assert len(list((out / "runs").glob("*.json"))) == n_runs
    with open(out / "periods.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == n_runs * q["periods"]
    assert {"strategy", "density", "start_point", "seed", "period", "steps", "outcome"} <= set(rows[0])
    assert {r["outcome"] for r in rows} <= {"goal", "collision", "timeout"}
    assert all(0 < int(r["steps"]) <= q["max_steps"] for r in rows)
    assert {r["strategy"] for r in rows} == {*DEFAULT_STRATEGIES, "pqa[engineered]", "ra[engineered]"}
    for name in ("eval.csv", "eval_curve_per_seed.csv", "eval_curve.csv", "learning_speed.csv", "per_seed.csv",
                 "per_task.csv", "results.csv", "tests.csv"):
        assert (out / name).stat().st_size > 0
    for name in ("fig5_steps.png", "fig6_completion.png", "learning_curves.png", "fig7_trajectory.png"):
        with Image.open(out / name) as im:
            assert im.format == "PNG"
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["experiment"] == "paper" and cfg["packages"]["pymunk"] and "commit" in cfg["git"]
    assert len(cfg["runs"]) == n_runs and "0.1" in cfg["env_config"]
    summary = (out / "summary.md").read_text()
    assert "Smoke run" in summary and "PQA completes the task more often than RA" in summary
    assert "**reproduced**" not in summary and "**contradicted" not in summary  # 1 seed: no verdicts
    assert not list(out.rglob("*.tmp"))
