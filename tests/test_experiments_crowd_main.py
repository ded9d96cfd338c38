"""Tests of ``python -m experiments.crowd``: a smoke run with every output, resume after an interrupted run
(a killed driver loses no finished run and leaves no worker behind), and identical results from the
process pool and Ray backends."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from PIL import Image

from experiments import files, runner
from experiments.crowd.evaluation import without_timings
from experiments.crowd.run import run_crowd
from experiments.crowd.spec import CrowdSpec

SMOKE = ["--quick", "--agents", "2", "--densities", "0.1", "--scenario", "random", "--strategies", "pqa,ra",
         "--no-progress"]


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "experiments.crowd", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=180)


@pytest.mark.slow
def test_smoke_run_writes_every_output_and_resumes(tmp_path):
    out = tmp_path / "crowd"
    res = _cli(*SMOKE, "--workers", "1", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert str(out / "summary.md") in res.stdout and "layered:pqa" in res.stdout
    for name in ("learning_curves.png", "final_completion.png", "final_contacts_robot.png", "trajectory.png"):
        with Image.open(out / name) as im:
            assert im.format == "PNG"
    with Image.open(out / "episode.gif") as im:
        assert im.format == "GIF" and im.n_frames > 1
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["experiment"] == "crowd" and cfg["git"]["commit"] and cfg["packages"]["numpy"]
    summary = (out / "summary.md").read_text()
    assert "## The answer: PQA against RA" in summary and "matched the recorded positions exactly" in summary

    # resume: a finished run is skipped; a missing and a half-written run file are redone, same results
    files = sorted((out / "runs").glob("*.json"))
    keep, gone, torn = files[0], files[1], files[-1]
    before = {p.name: p.read_text() for p in files}
    mtime = keep.stat().st_mtime_ns
    gone.unlink()
    torn.write_text(before[torn.name][: len(before[torn.name]) // 2])
    res = _cli(*SMOKE, "--workers", "1", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert keep.stat().st_mtime_ns == mtime
    for p in (gone, torn):
        assert without_timings(json.loads(p.read_text())["result"]) == without_timings(
            json.loads(before[p.name])["result"])
    reused = len(files) - len({gone, torn})
    assert f"{reused} of {len(files)} runs were reused" in (out / "summary.md").read_text()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _children(pid: int) -> list[int]:
    """Child process ids of ``pid`` (Linux ``/proc``)."""
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


@pytest.mark.slow
def test_kill_mid_run_loses_no_finished_run(tmp_path):
    out = tmp_path / "crowd"
    # units of one run: the runs' files land one by one (two workers' units of four equal runs finish, and
    # are saved, within milliseconds of each other: the kill could come after both)
    args = [*SMOKE, "--seeds", "4", "--workers", "2", "--batch-size", "1", "--out", str(out)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "experiments.crowd", *args], cwd=tmp_path, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "runs").glob("*.json")):
        time.sleep(0.02)
    workers = _children(proc.pid)  # the pool's processes (and its resource tracker)
    assert workers or not Path(f"/proc/{proc.pid}/task").exists(), "expected pool worker processes"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)], "pool workers outlived the killed driver"
    done = {p.name: p.read_text() for p in (out / "runs").glob("*.json")}
    assert 0 < len(done) < 8, f"the kill should land mid-study, found {len(done)} of 8 runs finished"
    for text in done.values():
        json.loads(text)  # every file that is there is whole
    res = _cli(*args, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert len(list((out / "runs").glob("*.json"))) == 8
    for name, text in done.items():
        assert (out / "runs" / name).read_text() == text  # finished runs were kept, not redone


@pytest.mark.slow
def test_process_pool_and_ray_give_identical_results(tmp_path):
    ray = pytest.importorskip("ray")
    specs = [CrowdSpec("layered", s, "random", 0.1, 2, seed, 2, 1, 40) for s in ("pqa", "ra") for seed in (0, 1)]
    pooled = runner.execute(specs, run_crowd, tmp_path / "pool", workers=2, progress=False)
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        remote = runner.execute(specs, run_crowd, tmp_path / "ray", backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert [r["key"] for r in pooled] == [r["key"] for r in remote]
    assert [without_timings(r["result"]) for r in pooled] == [without_timings(r["result"]) for r in remote]


@pytest.mark.slow
def test_batched_and_run_by_run_studies_write_the_same_tables(tmp_path):
    """The CLI with its batches of runs (default) and with --batch-size 0 (every run alone through the
    PettingZoo dicts): the same raw tables, cell by cell, but for the measured seconds."""
    flags = ["--quick", "--agents", "3", "--densities", "0.2", "--scenario", "random", "--seeds", "2",
             "--no-progress", "--no-gif", "--workers", "1"]
    for name, extra in (("batched", []), ("alone", ["--batch-size", "0"])):
        res = _cli(*flags, *extra, "--out", str(tmp_path / name), cwd=tmp_path)
        assert res.returncode == 0, res.stderr[-2000:]
    for table in ("robots.csv", "teams.csv", "endpoints.csv", "diagnostics.csv"):
        a, b = (files.read_csv(tmp_path / d / table) for d in ("batched", "alone"))
        assert a == b and a, table
    drop = ("train_seconds",)
    a, b = ([{k: v for k, v in r.items() if k not in drop} for r in files.read_csv(tmp_path / d / "progress.csv")]
            for d in ("batched", "alone"))
    assert a == b
