"""Tests of experiments.paper.args: budgets, specs and clear flag errors."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from experiments.paper import args as paper_args


def test_quick_specs_and_identity():
    args = paper_args.parse_args(["--quick", "--strategies", "pqa,random", "--arms", "none"])
    specs = paper_args.make_specs(args)
    q = paper_args.QUICK
    assert len(specs) == 2 * len(paper_args.DEFAULT_DENSITIES) * q["seeds"] * q["start_points"]
    assert {(s.sensor_layout, s.training, s.learner) for s in specs} == {("paper", "two_phase", "")}
    assert {s.strategy for s in specs} == {"pqa", "ra"} and {s.periods for s in specs} == {q["periods"]}
    assert paper_args.identity(args) == paper_args.identity(paper_args.parse_args(
        ["--quick", "--strategies", "pqa,ra", "--workers", "1", "--arms", "none"]))


def test_the_default_arms_change_one_thing_each():
    args = paper_args.parse_args(["--quick"])
    arms = {(s.arm, s.sensor_layout, s.training, s.learner, s.phase_one_periods) for s in paper_args.make_specs(args)}
    p1 = paper_args.QUICK["phase_one_periods"]
    assert arms == {
        ("pqa", "paper", "two_phase", "", p1), ("ra", "paper", "two_phase", "", p1),
        ("pqa[sensor_layout=front]", "front", "two_phase", "", p1),
        ("pqa[rank_rule=bisector]", "paper", "two_phase", "rank_rule=bisector", p1),
        ("pqa+online", "paper", "online", "", 0)}


@pytest.mark.parametrize("flags,message", [
    (["--densities", "0.9"], "density"), (["--strategies", "pqa,bogus"], "strategy"),
    (["--seeds", "0"], "must lie in"), (["--frobnicate"], "unrecognized"), (["--final-distance", "700"], "final"),
    (["--arms", "none,online"], "stands alone"), (["--arms", "bogus"], "arm"),
])
def test_bad_flags_exit_with_a_clear_message(tmp_path, flags, message):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-m", "experiments.paper", *flags], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and message in res.stderr
