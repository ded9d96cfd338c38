"""Tests of experiments.provenance: config.json contents and the reuse/revision note of a summary."""

from __future__ import annotations

import json

import numpy as np

from experiments import provenance


def test_write_config_has_provenance(tmp_path):
    p = provenance.write_config(tmp_path, "toy", {"seeds": 2}, runs=["a"])
    data = json.loads(p.read_text())
    assert data["experiment"] == "toy" and data["args"] == {"seeds": 2} and data["runs"] == ["a"]
    assert data["packages"]["numpy"] == np.__version__ and "commit" in data["git"]


def test_reuse_note_counts_reused_runs_and_names_their_revision():
    recs = [{"key": "a", "provenance": {"git": "abc123"}}, {"key": "b", "provenance": {"git": "abc123"}}]
    assert provenance.code_revisions(recs) == ["abc123"]
    assert provenance.reuse_note(recs, set()) == "All 2 runs ran in this invocation (revision abc123)."
    note = provenance.reuse_note(recs, {"a"})
    assert note.startswith("1 of 2 runs were reused") and "abc123" in note and "Note" not in note
    mixed = recs + [{"key": "c", "provenance": {"git": "def456"}}]
    assert "2 code revisions" in provenance.reuse_note(mixed, {"a", "b"})


def test_git_revision_reads_the_commit_without_touching_the_index(tmp_path):
    import os
    import shutil
    import subprocess

    import pytest

    if shutil.which("git") is None:
        pytest.skip("git not installed")
    env = dict(os.environ, GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@t", GIT_COMMITTER_NAME="t",
               GIT_COMMITTER_EMAIL="t@t")

    def git(*args):
        return subprocess.run(["git", *args], cwd=tmp_path, env=env, check=True, capture_output=True,
                              text=True).stdout.strip()

    git("init", "-q")
    (tmp_path / "f.txt").write_text("one\n")
    git("add", "f.txt")
    git("commit", "-qm", "first")
    git("pack-refs", "--all")  # the branch now lives in packed-refs only
    sha = git("rev-parse", "HEAD")
    index = tmp_path / ".git" / "index"
    os.utime(tmp_path / "f.txt", ns=(1, 1))  # stale stat data: `git status` would rewrite the index here
    before = index.stat().st_mtime_ns, index.read_bytes()
    (tmp_path / ".git" / "index.lock").write_text("")  # someone else is committing right now
    assert provenance.git_revision(tmp_path) == {"commit": sha, "dirty": False}
    assert (index.stat().st_mtime_ns, index.read_bytes()) == before
    (tmp_path / "f.txt").write_text("two\n")
    assert provenance.git_revision(tmp_path) == {"commit": sha, "dirty": True}
    assert provenance.git_revision("/") == {"commit": None, "dirty": None}  # not in a repository
