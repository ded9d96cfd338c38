"""Tests of experiments.paper.args: budgets, specs and clear flag errors."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from experiments.paper import args as paper_args


def test_quick_specs_and_identity():
    args = paper_args.parse_args(["--quick", "--strategies", "pqa,random"])
    specs = paper_args.make_specs(args)
    q = paper_args.QUICK
    assert len(specs) == 2 * len(paper_args.DEFAULT_DENSITIES) * q["seeds"] * q["start_points"]
    assert {s.strategy for s in specs} == {"pqa", "ra"} and {s.periods for s in specs} == {q["periods"]}
    assert paper_args.identity(args) == paper_args.identity(paper_args.parse_args(
        ["--quick", "--strategies", "pqa,ra", "--workers", "1"]))


@pytest.mark.parametrize("flags,message", [
    (["--densities", "0.9"], "density"), (["--strategies", "pqa,bogus"], "strategy"),
    (["--seeds", "0"], "must lie in"), (["--frobnicate"], "unrecognized"), (["--final-distance", "700"], "final"),
])
def test_bad_flags_exit_with_a_clear_message(tmp_path, flags, message):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-m", "experiments.paper", *flags], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and message in res.stderr
