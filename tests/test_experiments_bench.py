"""Tiny-budget smoke runs of the throughput benchmarks (the figures themselves live in BENCHMARKS.md)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.bench import mpe2_spread

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, OMP_NUM_THREADS="1")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, env=ENV, capture_output=True, text=True,
                          timeout=600)


def test_mpe2_spread_finds_either_version():
    pytest.importorskip("mpe2")
    spread = mpe2_spread()
    assert spread is not None and spread.__name__.split(".")[-1] in ("simple_spread_v4", "simple_spread_v3")


def test_bench_prints_every_table():
    res = run("experiments.bench", "--agents", "2", "--repeats", "1", "--seconds", "0.05", "--worlds", "2",
              "--mappo-frames", "0")
    assert res.returncode == 0, res.stderr[-2000:]
    for heading in ("Steady state", "Default rules", "Batched env", "learner"):
        assert heading in res.stdout
    row = next(line for line in res.stdout.splitlines() if line.startswith("| 2 |") and "x |" in line)
    assert "nan" not in row.split("|")[2]  # our own rate is always measured


@pytest.mark.slow
def test_bench_vector_with_mappo():
    pytest.importorskip("benchmarl")
    pytest.importorskip("vmas")
    res = run("experiments.bench_vector", "--worlds", "2", "--agents", "2", "--repeats", "1", "--seconds", "0.05",
              "--mappo-frames", "120", "--mappo-envs", "2")
    assert res.returncode == 0, res.stderr[-2000:]
    assert "VMAS navigation" in res.stdout and "batched env |" in res.stdout


def test_bad_flags_are_rejected():
    res = run("experiments.bench_vector", "--worlds", "0")
    assert res.returncode != 0 and "--worlds" in res.stderr
