"""Tests of experiments.crowd.args: defaults, budgets, the specs they mean, and clear flag errors."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from experiments.crowd import args as crowd_args


def test_default_and_quick_specs():
    args = crowd_args.parse_args([])
    specs = crowd_args.make_specs(args)
    n_settings = len(args.scenario) * len(args.densities) * len(args.agents)
    assert len(specs) == n_settings * args.seeds * len(args.strategies)
    assert {s.train_periods for s in specs} == {crowd_args.DEFAULT["train_periods"]}
    assert sum(s.record for s in specs) == n_settings * len(args.strategies)
    quick = crowd_args.make_specs(crowd_args.parse_args(["--quick", "--policy", "layered,apf"]))
    assert {s.train_periods for s in quick if s.policy == "apf"} == {0}


def test_identity_leaves_out_execution_flags():
    a = crowd_args.parse_args(["--workers", "1", "--no-progress", "--out", "x"])
    b = crowd_args.parse_args(["--workers", "2"])
    assert crowd_args.identity(a) == crowd_args.identity(b)
    assert crowd_args.identity(a) != crowd_args.identity(crowd_args.parse_args(["--seeds", "2"]))


@pytest.mark.parametrize("flags,message", [
    (["--agents", "0"], "agent count"), (["--policy", "nosuch"], "unknown policy"),
    (["--strategies", "pqa,zzz"], "strategy"), (["--scenario", "maze"], "scenario"),
    (["--address", "x:1"], "--backend ray"), (["--agents", "5000"], "agent count"),
    (["--strategies", "ra,random"], "given twice"),
])
def test_bad_flags_exit_with_a_clear_message(tmp_path, flags, message):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-m", "experiments.crowd", *flags], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and message in res.stderr, res.stderr


def test_dynamic_avoidance_preset_and_default_crossing_setting():
    assert "circle_swap" in crowd_args.parse_args([]).scenario  # robots that meet, in the default study
    args = crowd_args.parse_args(["--dynamic-avoidance"])
    assert (args.agents, args.scenario, args.densities, args.strategies) == (
        [1, 2, 4, 8, 16, 32], ["circle_swap"], [0.0], ["pqa", "ra", "pqa_all"])
    assert args.train_periods == crowd_args.DYNAMIC_BUDGET["train_periods"]
    assert crowd_args.parse_args(["--dynamic-avoidance", "--agents", "2,4"]).agents == [2, 4]  # flags still win
