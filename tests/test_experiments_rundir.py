"""Tests of experiments.rundir: a new directory per invocation (nothing overwritten), resume only on the same
configuration, clear errors for files and foreign directories, and one driver per directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.rundir import IDENTITY_FILE, RunDirError, RunDirLock, identity_hash, run_directory

ID = {"seeds": 5, "agents": [8]}


def test_new_directory_per_invocation_with_a_latest_link(tmp_path):
    with run_directory(None, "crowd", ID, root=tmp_path) as (a, resumed):
        assert not resumed and a.parent == tmp_path and a.name.startswith(f"crowd-{identity_hash('crowd', ID)}-")
        (a / "summary.md").write_text("first")
    with run_directory(None, "crowd", ID, root=tmp_path) as (b, _):
        assert b != a  # same configuration, same second: still a new directory
    assert (a / "summary.md").read_text() == "first"
    assert (tmp_path / "crowd-latest").resolve() == b
    assert json.loads((b / IDENTITY_FILE).read_text())["args"] == ID
    assert identity_hash("crowd", ID) != identity_hash("crowd", {**ID, "seeds": 4}) != identity_hash("paper", ID)


def test_out_resumes_only_the_same_configuration(tmp_path):
    out = tmp_path / "mine"
    with run_directory(out, "crowd", ID) as (path, resumed):
        assert (path, resumed) == (out, False)
        (out / "runs").mkdir()
    with run_directory(out, "crowd", ID) as (_, resumed):
        assert resumed
    with pytest.raises(RunDirError, match=r"another configuration \(--seeds 5 there, 3 now\)"):
        with run_directory(out, "crowd", {**ID, "seeds": 3}):
            pass
    with pytest.raises(RunDirError, match="holds a 'crowd' run, not 'paper'"):
        with run_directory(out, "paper", ID):
            pass


def test_out_that_is_a_file_or_a_foreign_directory(tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("x")
    with pytest.raises(RunDirError, match="is a file, not a directory"):
        with run_directory(f, "crowd", ID):
            pass
    other = tmp_path / "photos"
    other.mkdir()
    (other / "a.jpg").write_text("x")
    with pytest.raises(RunDirError, match="no run directory"):
        with run_directory(other, "crowd", ID):
            pass
    assert sorted(p.name for p in other.iterdir()) == [".lock", "a.jpg"]


def test_a_directory_that_cannot_be_created_or_written_names_its_path(tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("x")
    with pytest.raises(RunDirError, match=r"--out .*notes.txt/sub cannot be created \(Not a directory\)"):
        with run_directory(f / "sub", "crowd", ID):
            pass
    with pytest.raises(RunDirError, match=r"the run root .*notes.txt/runs cannot be created"):
        with run_directory(None, "crowd", ID, root=f / "runs"):
            pass
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        with pytest.raises(RunDirError, match="cannot write the lock file"):
            with run_directory(locked, "crowd", ID):
                pass
    assert f.read_text() == "x"


def test_lock_stops_a_second_driver(tmp_path):
    with run_directory(tmp_path / "d", "crowd", ID) as (path, _):
        with pytest.raises(RunDirError, match=f"another driver \\(pid {os.getpid()}\\) is writing"):
            with run_directory(path, "crowd", ID):
                pass
    with RunDirLock(path):  # released at the end of the first
        pass


@pytest.mark.slow
def test_cli_refuses_a_locked_directory_and_a_file(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    flags = ["--quick", "--agents", "2", "--densities", "0.1", "--scenario", "random", "--strategies", "pqa,ra",
             "--no-progress", "--workers", "1"]

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "experiments.crowd", *flags, *args], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=180)

    res = cli()
    assert res.returncode == 0, res.stderr[-2000:]
    made = [p for p in (tmp_path / "runs").iterdir() if not p.is_symlink()]
    assert len(made) == 1 and f"run directory: {made[0]}" in res.stdout
    with RunDirLock(made[0]):
        res = cli("--out", str(made[0]))
    assert res.returncode == 2 and "another driver" in res.stderr and "Traceback" not in res.stderr
    res = cli("--out", str(made[0] / "summary.md"))
    assert res.returncode == 2 and "is a file, not a directory" in res.stderr
    res = cli("--seeds", "2", "--out", str(made[0]))
    assert res.returncode == 2 and "another configuration (--seeds 1 there, 2 now)" in res.stderr
    res = cli("--out", str(made[0]))
    assert res.returncode == 0 and "resuming" in res.stdout and "2 of 2 runs were reused" in Path(
        made[0] / "summary.md").read_text()
