"""Tests of experiments.cli: list flags, bounded ints, budgets, and one strategy vocabulary shared with
``make_policy``."""

from __future__ import annotations

import argparse

import pytest

from experiments import cli
from swarmpqa.learning.config import STRATEGY_ALIASES, STRATEGY_NAMES
from swarmpqa.policy import make_policy


def test_list_of_parses_checks_and_rejects_repeats():
    parse = cli.list_of(float, "density", lo=0.0, hi=0.5)
    assert parse("0.1, 0.2") == [0.1, 0.2]
    for bad, msg in (("", "comma-separated"), ("x", "not a valid density"), ("0.7", "must lie in"),
                     ("0.1,0.1", "given twice")):
        with pytest.raises(argparse.ArgumentTypeError, match=msg):
            parse(bad)
    with pytest.raises(argparse.ArgumentTypeError, match="choose from"):
        cli.list_of(str, "scenario", choices=("random",))("maze")


def test_strategy_flag_speaks_the_learners_vocabulary():
    parse = cli.strategy_list()
    assert parse("pqa,random,pqa_fixed") == ["pqa", "ra", "pqa_fixed"]
    with pytest.raises(argparse.ArgumentTypeError, match="given twice"):
        parse("ra,random")
    with pytest.raises(argparse.ArgumentTypeError, match="not a valid strategy"):
        parse("ppo")
    assert set(cli.STRATEGY_CHOICES) == {*STRATEGY_NAMES, *STRATEGY_ALIASES}


@pytest.mark.parametrize("name", cli.STRATEGY_CHOICES)
def test_every_cli_strategy_builds_the_same_learner_as_the_python_api(name):
    import swarmpqa

    env = swarmpqa.parallel_env(n_agents=2, obstacle_density=0.0, max_steps=5)
    policy, options = cli.policy_options(cli.LAYERED, name)
    a = make_policy(policy, env, seed=0, **options).config
    b = make_policy("layered", env, seed=0, strategy=name).config
    assert a == b
    assert (a.coordinator == "fixed") == name.endswith("_fixed")


def test_policy_options_for_other_policies():
    assert cli.policy_options("apf", "-") == ("apf", {})
    with pytest.raises(ValueError, match="takes no strategy"):
        cli.policy_options("apf", "pqa")
    with pytest.raises(ValueError, match="strategy"):
        cli.policy_options("layered", "ppo")


def test_bounded_int_and_fill_budget():
    assert cli.bounded_int(1, 3)("2") == 2
    with pytest.raises(argparse.ArgumentTypeError, match="must lie in"):
        cli.bounded_int(1, 3)("4")
    budget = {"seeds": 5, "agents": [8]}
    args = argparse.Namespace(seeds=None, agents=None)
    cli.fill_budget(args, budget)
    args.agents.append(16)
    assert (args.seeds, budget["agents"]) == (5, [8])  # a copy: the defaults stay as they were


def test_writable_out_dir_is_made_before_work_and_names_its_problem(tmp_path):
    from experiments.cli import writable_out_dir

    assert writable_out_dir(str(tmp_path / "a" / "b"), "x") == tmp_path / "a" / "b"
    assert list((tmp_path / "a" / "b").iterdir()) == []  # the write probe is gone
    (tmp_path / "f").write_text("keep")
    with pytest.raises(SystemExit, match="--out .* is a file"):
        writable_out_dir(str(tmp_path / "f"), "x")
    with pytest.raises(SystemExit, match=r"--out .*f/sub cannot be written \(Not a directory\)"):
        writable_out_dir(str(tmp_path / "f" / "sub"), "x")
    assert (tmp_path / "f").read_text() == "keep"


HELP_MODULES = ("experiments.crowd", "experiments.paper", "experiments.leaderboard", "experiments.bench",
                "experiments.bench.vector", "experiments.bench.flights", "experiments.bench.trainers",
                "experiments.bench.memory", "experiments.bench.report", "experiments.bench.learner",
                "examples.sb3_ppo", "examples.benchmarl_mappo")


@pytest.mark.parametrize("module", HELP_MODULES)
def test_every_experiment_cli_prints_its_help(module):
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.startswith("usage: ") and "--" in res.stdout


def test_every_module_the_docs_run_exists():
    # the README and BENCHMARKS name modules by their `python -m` path; a moved module must not leave a stale one
    import importlib.util
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    named = set()
    for doc in ("README.md", "BENCHMARKS.md"):
        named |= set(re.findall(r"python -m ((?:experiments|examples)(?:\.\w+)*)", (root / doc).read_text()))
    assert {"experiments.crowd", "experiments.bench", "examples.sb3_ppo"} <= named
    missing = sorted(m for m in named if importlib.util.find_spec(m) is None)
    assert not missing, missing
