"""Tests of experiments.report: confidence intervals, tests, provenance."""

from __future__ import annotations

import json
import math

import numpy as np
from scipy import stats

from experiments import report


def test_mean_ci_matches_t_interval():
    x = [1.0, 2.0, 4.0, 7.0]
    m, lo, hi, n = report.mean_ci(x)
    ref = stats.t.interval(0.95, 3, loc=np.mean(x), scale=stats.sem(x))
    assert n == 4 and m == 3.5 and np.allclose([lo, hi], ref)


def test_mean_ci_edge_cases():
    assert report.mean_ci([])[3] == 0 and math.isnan(report.mean_ci([])[0])
    m, lo, hi, n = report.mean_ci([2.0, float("nan")])
    assert (m, n) == (2.0, 1) and math.isnan(lo) and math.isnan(hi)


def test_compare_detects_a_clear_difference_and_pairs():
    rng = np.random.default_rng(0)
    a = rng.normal(10, 1, 12)
    b = a - 3 + rng.normal(0, 0.1, 12)
    res = report.compare(a, b, paired=True)
    assert res["diff"] > 2.5 and res["paired_p"] < 1e-6
    assert res["welch_p"] < 1e-3 and res["mannwhitney_p"] < 1e-3
    assert res["diff_lo"] < res["diff"] < res["diff_hi"]
    assert report.verdict(res).startswith("higher") and "significant" in report.verdict(res)


def test_compare_no_difference_is_not_significant():
    res = report.compare([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], paired=True)
    assert res["diff"] == 0 and res["paired_p"] == 1.0
    assert "not significant" in report.verdict(res)
    assert "too few" in report.verdict(report.compare([1.0], [2.0]))


def test_group_by_keeps_first_seen_order_and_nanmean_skips_missing():
    rows = [{"s": "ra", "v": 1}, {"s": "pqa", "v": 3}, {"s": "ra", "v": 5}]
    groups = report.group_by(rows, ["s"])
    assert list(groups) == [("ra",), ("pqa",)] and [r["v"] for r in groups[("ra",)]] == [1, 5]
    assert report.nanmean([1.0, float("nan"), None, 3.0]) == 2.0 and math.isnan(report.nanmean([]))


def test_write_config_has_provenance(tmp_path):
    p = report.write_config(tmp_path, "toy", {"seeds": 2}, runs=["a"])
    data = json.loads(p.read_text())
    assert data["experiment"] == "toy" and data["args"] == {"seeds": 2} and data["runs"] == ["a"]
    assert data["packages"]["numpy"] == np.__version__ and "commit" in data["git"]


def test_markdown_table_and_fmt():
    t = report.markdown_table(["a", "b"], [[1, report.fmt_ci(1.0, 0.5, 1.5)]])
    assert t.splitlines()[0] == "| a | b |" and "1 [0.5, 1.5]" in t
    assert report.fmt_ci(float("nan"), 0, 0) == "n/a"


def test_revision_note_only_when_runs_mix_code_versions():
    same = [{"provenance": {"git": "abc"}}, {"provenance": {"git": "abc"}}]
    assert report.code_revisions(same) == ["abc"] and report.revision_note(same) == ""
    mixed = same + [{"provenance": {"git": "def"}}]
    assert "2 code revisions" in report.revision_note(mixed)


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
    assert report.git_revision(tmp_path) == {"commit": sha, "dirty": False}
    assert (index.stat().st_mtime_ns, index.read_bytes()) == before
    (tmp_path / "f.txt").write_text("two\n")
    assert report.git_revision(tmp_path) == {"commit": sha, "dirty": True}
    assert report.git_revision("/") == {"commit": None, "dirty": None}  # not in a repository
