"""Tiny-budget smoke runs of ``python -m experiments.bench``, ``experiments.bench.vector`` and
``experiments.bench.memory``: every table row is measured (no ``nan`` where a peer belongs), and a
missing peer stops the run loudly. The figures themselves live in BENCHMARKS.md."""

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
    pytest.importorskip("vmas")
    res = subprocess.run([sys.executable, "-m", "experiments.bench", "--agents", "4", "--repeats", "1", "--seconds",
                          "0.05", "--rule-steps", "100", "--learner-steps", "20", "--worlds", "2",
                          "--mappo-frames", "0"], cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "peer: mpe2.simple_spread_v" in res.stdout
    steady, rules, batched, learner = _rows(res.stdout)
    ours, peer, ratio = (float(x.replace(",", "").rstrip("x")) for x in steady[1:4])
    assert ours > 0 and peer > 0 and math.isclose(ratio, ours / peer, rel_tol=0.06, abs_tol=0.05)
    assert float(rules[1].replace(",", "")) > 0 and "nan" not in rules[2] + rules[4]
    vec, vmas_rate, vec_ratio = (float(batched[k].replace(",", "").rstrip("x")) for k in (1, 3, 4))
    assert vec > 0 and vmas_rate > 0 and math.isclose(vec_ratio, vec / vmas_rate, rel_tol=0.06, abs_tol=0.05)
    assert float(learner[1]) > 0


def test_bench_fails_loudly_without_its_peer(monkeypatch, capsys):
    from experiments.bench import env as bench

    monkeypatch.setitem(sys.modules, "mpe2", None)  # "import mpe2" now raises ImportError
    with pytest.raises(SystemExit, match="MPE2 peer cannot be imported"):
        bench.main(["--agents", "2", "--repeats", "1", "--seconds", "0.01"])
    assert "agent-steps/s" not in capsys.readouterr().out  # stopped before measuring anything


def test_bench_memory_runs_with_a_tiny_budget():
    res = subprocess.run([sys.executable, "-m", "experiments.bench.memory", "--agents", "2", "--agent-steps", "4000",
                          "--resets", "20", "--new-map-resets", "10"], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    rows = [line for line in res.stdout.splitlines() if line.startswith("| ")]
    assert len(rows) == 3 and "per 100k agent-steps" in rows[0] and all("MB" in r for r in rows)


def test_mpe2_spread_finds_either_version():
    pytest.importorskip("mpe2")
    from experiments.bench.env import mpe2_spread

    assert mpe2_spread().__name__.split(".")[-1] in ("simple_spread_v4", "simple_spread_v3")


@pytest.mark.slow
def test_bench_vector_with_mappo():
    pytest.importorskip("benchmarl")
    pytest.importorskip("vmas")
    res = subprocess.run([sys.executable, "-m", "experiments.bench.vector", "--worlds", "2", "--agents", "2",
                          "--repeats", "1", "--seconds", "0.05", "--mappo-frames", "120", "--mappo-envs", "2"],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    env_row, *mappo = _rows(res.stdout) or [[]]
    assert float(env_row[3].replace(",", "")) > 0  # the VMAS peer was measured
    assert "batched env |" in res.stdout and "PettingZooWrapper" in res.stdout


def test_bench_vector_rejects_bad_flags_and_fails_loudly_without_vmas(monkeypatch):
    res = subprocess.run([sys.executable, "-m", "experiments.bench.vector", "--worlds", "0"], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode != 0 and "--worlds" in res.stderr
    from experiments.bench import vector as bench_vector

    monkeypatch.setitem(sys.modules, "vmas", None)
    with pytest.raises(SystemExit, match="VMAS peer cannot be imported"):
        bench_vector.main(["--worlds", "2", "--mappo-frames", "0"])


def test_bench_flights_splits_the_batched_step_and_prints_its_table(capsys):
    from experiments.bench import flights as bench_flights

    got = bench_flights.measure(4, runs=2, periods=1)
    assert got["agent_steps"] > 0 and got["learner_us"] > 0 and got["env_us"] > 0 and 0 < got["share"]
    calls = [got["context_us"], got["select_us"], got["update_us"]]
    assert all(c > 0 for c in calls) and sum(calls) <= got["learner_us"]  # the calls are part of the learners' time
    from swarmpqa.learning.batch import LearnerBatch

    assert LearnerBatch.context.__name__ == "context"  # the timing wrappers are gone again
    assert bench_flights.main(["--agents", "3", "--runs", "2", "--periods", "1", "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 3 and "| 3 | 2 |" in out


def test_bench_resets_times_the_reset_and_its_parts_and_prints_its_table(capsys):
    from experiments.bench import resets as bench_resets

    got = bench_resets.measure(3, 0.1, resets=5)
    assert set(got) == {"reset_us", "place_us", "physics_us"} and all(v > 0 for v in got.values())
    assert bench_resets.main(["--agents", "3", "--densities", "0.1", "--resets", "3", "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 3 and "| 3 | 0.1 |" in out
    with pytest.raises(SystemExit):
        bench_resets.main(["--densities", "dense"])


def test_bench_trainers_times_every_trainer_and_prints_its_table(capsys):
    pytest.importorskip("torchrl")
    pytest.importorskip("stable_baselines3")
    from experiments.bench import trainers as bench_trainers

    got = bench_trainers.measure("dqn", worlds=2, steps=200, options={"hidden": (16,), "learning_starts": 20})
    assert got["agent_steps"] >= 200 and got["seconds"] > 0 and got["updates"] > 0
    assert bench_trainers.main(["--worlds", "2", "--steps", "200", "--repeats", "1",
                                "--trainer", "mappo:hidden=16|,steps_per_batch=16",
                                "--trainer", "sb3_ppo:hidden=16|,n_steps=16"]) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("| ") and "trainer" not in ln]
    assert {ln.split("|")[1].strip() for ln in rows} == {"mappo", "sb3_ppo", "dqn"}
    assert all(float(ln.split("|")[3].replace(",", "")) > 0 for ln in rows)
    with pytest.raises(SystemExit):
        bench_trainers.main(["--policy", "apf"])


def test_bench_trainers_sets_our_mappo_beside_benchmarl_on_the_same_collections():
    pytest.importorskip("torchrl")
    pytest.importorskip("benchmarl")
    from experiments.bench import trainers as bench_trainers

    ours, theirs = bench_trainers.benchmarl_pair(worlds=2, steps=600)
    assert ours > 0 and theirs > 0
