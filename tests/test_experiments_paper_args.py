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
    assert {(s.sensor_layout, s.training, s.learner) for s in specs} == {("paper", "two_phase", "preset=paper")}
    assert {s.strategy for s in specs} == {"pqa", "ra"} and {s.periods for s in specs} == {q["periods"]}
    assert paper_args.identity(args) == paper_args.identity(paper_args.parse_args(
        ["--quick", "--strategies", "pqa,ra", "--workers", "1", "--arms", "none"]))


def test_the_arms_change_one_thing_each():
    assert paper_args.parse_args(["--quick"]).arms == ["engineered"]  # the default: the published and ours
    args = paper_args.parse_args(["--quick", "--arms", "engineered,layout,bisector,online"])
    arms = {(s.arm, s.sensor_layout, s.training, s.learner, s.phase_one_periods) for s in paper_args.make_specs(args)}
    p1 = paper_args.QUICK["phase_one_periods"]
    paper = "preset=paper"  # the default arm: the learner as published
    assert arms == {
        ("pqa", "paper", "two_phase", paper, p1), ("ra", "paper", "two_phase", paper, p1),
        ("pqa[engineered]", "paper", "two_phase", "", p1), ("ra[engineered]", "paper", "two_phase", "", p1),
        ("pqa[sensor_layout=front]", "front", "two_phase", paper, p1),
        ("pqa[rank_rule=bisector]", "paper", "two_phase", "preset=paper,rank_rule=bisector", p1),
        ("pqa+online", "paper", "online", paper, 0)}


def test_the_default_arm_builds_the_learner_as_published():
    """Black-box: the learner the default PQA arm builds has the paper's state (readings, speed, heading),
    all six actions selectable with eq. 4's probabilities (the -180 turn included, in open space), no
    shield, no override, no fading prior, the paper's rank lists, a_n = 1/(1+n) and gamma = 0.9."""
    import numpy as np

    from experiments.paper.spec import make_env
    from swarmpqa.policy import make_policy

    spec = next(s for s in paper_args.make_specs(paper_args.parse_args(["--quick"])) if s.arm == "pqa")
    env = make_env(spec)
    from experiments import cli, variants

    name, options = cli.policy_options(spec.policy, spec.strategy)
    agent = make_policy(name, env, seed=0, **options, **variants.learner_options(spec.phase_two, spec.learner))
    cfg = agent.config
    assert (cfg.shield, cfg.override_level, cfg.prior_fade, cfg.turnaround, cfg.rank_rule) == (
        False, 0, 0.0, "any", "paper")
    assert (cfg.direction_frame, cfg.speed_edges, cfg.gamma, cfg.learning_rate) == ("world", (0.5,), 0.9, None)
    obs, infos = env.reset(seed=3)
    env.reset(seed=3)
    counts = np.zeros(6, int)
    for _ in range(300):  # open space at the first step: every action drawn, the half turn too
        a = agent.act(obs, infos)
        counts[next(iter(a.values()))] += 1
    assert (counts > 0).all()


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
