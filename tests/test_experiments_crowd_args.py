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
    settings = {(s.scenario, s.density, s.n_agents) for s in specs}
    assert settings == {("random", d, n) for d in (0.1, 0.2) for n in (8, 16, 32)} | {("doorway", 0.1, 16)}
    assert {s.method for s in specs} == {"layered:pqa", "layered:ra", "layered:pqa_all", "layered:pqa[paper]",
                                         "layered:ra[paper]", "apf", "prior"}
    assert len(specs) == len(settings) * len(crowd_args.DEFAULT_ARMS) * args.seeds
    learners = [s for s in specs if s.policy == "layered"]
    assert {(s.budget, s.train_periods) for s in learners} == {(crowd_args.DEFAULT["budget"], 0)}
    assert {(s.budget, s.train_periods) for s in specs if s.policy != "layered"} == {(0, 0)}
    assert {(s.n_agents, s.eval_episodes) for s in specs} == {(8, 2), (16, 1), (32, 1)}  # about 16 robot-episodes
    assert sum(s.record for s in specs) == len(settings) * len(crowd_args.DEFAULT_ARMS)
    assert learners[0].eval_points() == [128, 256, 512, 1024, 2048, 4096, 8192]
    n8 = crowd_args.parse_args(["--agents", "8"])  # the README's main job is the default study
    assert crowd_args.make_specs(n8) == specs
    quick = crowd_args.make_specs(crowd_args.parse_args(["--quick", "--policy", "layered,apf"]))
    assert {s.train_periods for s in quick if s.policy == "apf"} == {0}
    periods = crowd_args.make_specs(crowd_args.parse_args(["--train-periods", "10", "--seeds", "1"]))
    assert {(s.budget, s.train_periods) for s in periods if s.policy == "layered"} == {(0, 10)}


def test_named_settings_and_methods_replace_the_default_study():
    sweep = crowd_args.parse_args(["--agents", "2,4", "--seeds", "1"])  # several counts: exactly those
    assert sweep.settings == [["random", d, n] for d in (0.1, 0.2) for n in (2, 4)]
    named = crowd_args.parse_args(["--agents", "16", "--scenario", "doorway", "--strategies", "pqa,ra", "--seeds", "1"])
    assert named.settings == [["doorway", 0.1, 16], ["doorway", 0.2, 16]]
    assert {s.method for s in crowd_args.make_specs(named)} == {"layered:pqa", "layered:ra"}
    ladder = crowd_args.parse_args(["--agents", "4", "--seeds", "1"])  # one count: its ladder and bottleneck
    assert [s[2] for s in ladder.settings] == [4, 8, 16, 4, 8, 16, 8]


def test_mask_adds_a_shielded_arm_of_every_policy_but_the_layered_learner():
    args = crowd_args.parse_args(["--agents", "4", "--scenario", "random", "--densities", "0.1", "--seeds", "1",
                                  "--policy", "apf,random,layered", "--strategies", "pqa", "--mask", "shield"])
    methods = [s.method for s in crowd_args.make_specs(args)]
    assert methods == ["apf", "random", "layered:pqa", "apf+shield", "random+shield"]
    default = crowd_args.parse_args(["--mask", "shield", "--seeds", "1"])  # the default arms, and APF shielded
    assert "apf+shield" in {s.method for s in crowd_args.make_specs(default)}
    assert "layered:pqa+shield" not in {s.method for s in crowd_args.make_specs(default)}
    from experiments.crowd.spec import CrowdSpec

    with pytest.raises(ValueError, match="CrowdSpec.mask"):
        CrowdSpec("layered", "pqa", "random", 0.1, 4, 0, 1, 1, 10, mask="shield")
    with pytest.raises(ValueError, match="CrowdSpec.mask"):
        CrowdSpec("apf", "-", "random", 0.1, 4, 0, 0, 1, 10, mask="helmet")


def test_identity_leaves_out_execution_flags():
    a = crowd_args.parse_args(["--workers", "1", "--no-progress", "--out", "x"])
    b = crowd_args.parse_args(["--workers", "2"])
    assert crowd_args.identity(a) == crowd_args.identity(b)
    assert crowd_args.identity(a) != crowd_args.identity(crowd_args.parse_args(["--seeds", "2"]))


@pytest.mark.parametrize("flags,message", [
    (["--agents", "0"], "agent count"), (["--policy", "nosuch"], "unknown policy"),
    (["--strategies", "pqa,zzz"], "strategy"), (["--scenario", "maze"], "scenario"),
    (["--address", "x:1"], "--backend ray"), (["--agents", "5000"], "agent count"),
    (["--strategies", "ra,random"], "given twice"), (["--policy", "apf:x"], "loads a saved policy of"),
    (["--policy", "mappo:no/such/folder"], "holds no checkpoint"), (["--train-steps", "0"], "--train-steps"),
    (["--policy", "layered", "--mask", "shield"], "no arm to mask"), (["--mask", "helmet"], "mask"),
])
def test_bad_flags_exit_with_a_clear_message(tmp_path, flags, message):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-m", "experiments.crowd", *flags], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and message in res.stderr, res.stderr


def test_dynamic_avoidance_preset_and_the_default_bottleneck():
    assert ["doorway", 0.1, 16] in crowd_args.parse_args([]).settings  # robots that must meet, by default
    args = crowd_args.parse_args(["--dynamic-avoidance"])
    assert (args.agents, args.scenario, args.densities, args.strategies) == (
        [1, 2, 4, 8, 16, 32], ["circle_swap"], [0.0], ["pqa", "ra", "pqa_all"])
    assert args.train_periods == crowd_args.DYNAMIC_BUDGET["train_periods"]
    assert crowd_args.parse_args(["--dynamic-avoidance", "--agents", "2,4"]).agents == [2, 4]  # flags still win


def test_trained_policies_get_an_agent_step_budget_and_as_many_evaluations():
    args = crowd_args.parse_args(["--policy", "layered,mappo,dqn", "--seeds", "1"])
    specs = crowd_args.make_specs(args)
    deep = [s for s in specs if s.policy in ("mappo", "dqn")]
    layered = [s for s in specs if s.policy == "layered"]
    assert deep and {(s.train_periods, s.train_steps, s.train_worlds) for s in deep} == {
        (0, crowd_args.DEFAULT["train_steps"], crowd_args.DEFAULT["train_worlds"])}
    assert {len(s.eval_points()) for s in deep} == {len(layered[0].eval_points())}  # the same schedule, in steps
    assert {s.train_steps for s in layered} == {0}
    custom = crowd_args.parse_args(["--policy", "sb3_ppo", "--train-steps", "1000", "--eval-every-steps", "300",
                                    "--scenario", "random"])
    assert crowd_args.make_specs(custom)[0].eval_points() == [0, 300, 600, 900, 1000]


def test_a_checkpoint_by_name_and_path_is_evaluated_without_training(tmp_path, capsys):
    pytest.importorskip("torch")
    from swarmpqa import parallel_env
    from swarmpqa.policy import make_policy

    folder = tmp_path / "mine"
    make_policy("dqn", parallel_env(n_agents=8), seed=0).save(folder)
    args = crowd_args.parse_args(["--policy", f"dqn:{folder}", "--seeds", "1", "--scenario", "random"])
    specs = crowd_args.make_specs(args)
    assert {(s.method, s.train_periods, s.train_steps, s.checkpoint) for s in specs} == {
        ("dqn:mine", 0, 0, str(folder))}
    assert len({s.checkpoint_sha for s in specs}) == 1 and specs[0].eval_points() == [0]
    make_policy("dqn", parallel_env(n_agents=8), seed=1).save(folder)  # a new save: another run key
    assert crowd_args.make_specs(args)[0].checkpoint_sha != specs[0].checkpoint_sha
    with pytest.raises(SystemExit):
        crowd_args.parse_args(["--policy", f"dqn:{folder},dqn:{tmp_path / 'x' / 'mine'}"])
    assert "both called 'dqn:mine'" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # saved for 8 robots: a study of 4 stops before it starts
        crowd_args.parse_args(["--policy", f"dqn:{folder}", "--agents", "4"])
    assert "does not fit 4 robots" in capsys.readouterr().err


def test_settings_flag_names_exactly_those_settings_and_first_seed_shifts_the_seeds():
    args = crowd_args.parse_args(["--settings", "random:0.1:8,doorway:0.1:16", "--first-seed", "100", "--seeds", "2",
                                  "--policy", "apf"])
    specs = crowd_args.make_specs(args)
    assert [(s.scenario, s.density, s.n_agents, s.seed, s.record) for s in specs] == [
        ("random", 0.1, 8, 100, True), ("random", 0.1, 8, 101, False),
        ("doorway", 0.1, 16, 100, True), ("doorway", 0.1, 16, 101, False)]
    base = crowd_args.make_specs(crowd_args.parse_args(["--settings", "random:0.1:8", "--seeds", "2",
                                                        "--policy", "apf"]))
    assert [s.seed for s in base] == [0, 1]  # the default first seed
    # a shifted seed is another map: seed 100 of the shifted study is seed 100 of a longer one
    longer = crowd_args.make_specs(crowd_args.parse_args(["--settings", "random:0.1:8", "--seeds", "101",
                                                          "--policy", "apf"]))
    from experiments.crowd.spec import run_seeds

    assert run_seeds(specs[0]) == run_seeds(longer[100])


@pytest.mark.parametrize("argv, needle", [
    (["--settings", "random:0.1"], "SCENARIO:DENSITY:ROBOTS"),
    (["--settings", "moon:0.1:8"], "scenario 'moon'"),
    (["--settings", "random:0.9:8"], "density '0.9'"),
    (["--settings", "random:0.1:0"], "robots '0'"),
    (["--settings", "random:0.1:x"], "not a valid setting"),
    (["--settings", "random:0.1:8,random:0.1:8"], "given twice"),
    (["--settings", "random:0.1:8", "--agents", "4"], "--settings names every setting"),
    (["--settings", "random:0.1:8", "--densities", "0.2"], "--settings names every setting"),
    (["--first-seed", "-1"], "--first-seed"),
])
def test_bad_settings_and_first_seed_are_usage_errors(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        crowd_args.parse_args(argv)
    assert exc.value.code == 2 and needle in capsys.readouterr().err


def test_device_goes_to_the_trained_policies_only_and_an_absent_one_is_refused(capsys):
    pytest.importorskip("torch")
    import torch

    args = crowd_args.parse_args(["--policy", "dqn,apf", "--device", "cpu", "--settings", "random:0.1:4",
                                  "--seeds", "1", "--quick"])
    assert {(s.policy, s.device) for s in crowd_args.make_specs(args)} == {("dqn", "cpu"), ("apf", "")}
    plain = crowd_args.parse_args(["--policy", "dqn", "--settings", "random:0.1:4", "--seeds", "1", "--quick"])
    assert {s.device for s in crowd_args.make_specs(plain)} == {""}
    bad = [["--policy", "apf", "--device", "cpu"], ["--policy", "dqn", "--device", "nope"]]
    if not torch.cuda.is_available():
        bad.append(["--policy", "dqn", "--device", "cuda"])
    for argv in bad:
        with pytest.raises(SystemExit) as exc:
            crowd_args.parse_args(argv)
        assert exc.value.code == 2 and "--device" in capsys.readouterr().err
    from experiments.crowd.spec import CrowdSpec

    with pytest.raises(ValueError, match="CrowdSpec.device"):
        CrowdSpec("apf", "-", "random", 0.1, 4, 0, 0, 1, 50, device="cpu")


def test_trainer_options_reach_the_trained_runs_checked_by_the_trainers_config(capsys):
    pytest.importorskip("stable_baselines3")
    args = crowd_args.parse_args(["--policy", "sb3_ppo,apf", "--trainer", "sb3_ppo:lr=0.001,hidden=32|32,batch_size=64",
                                  "--settings", "random:0.1:4", "--seeds", "1", "--quick"])
    specs = crowd_args.make_specs(args)
    assert {(s.policy, s.trainer_options) for s in specs} == {("sb3_ppo", "batch_size=64,hidden=32|32,lr=0.001"),
                                                             ("apf", "")}
    from experiments.crowd.spec import trainer_options

    assert trainer_options(next(s for s in specs if s.policy == "sb3_ppo")) == {"batch_size": 64, "hidden": (32, 32),
                                                                                "lr": 0.001}
    for argv, needle in ([["--trainer", "sb3_ppo:nope=1"], "unknown sb3_ppo option"],
                         [["--trainer", "sb3_ppo:lr=-1"], "sb3_ppo.lr"],
                         [["--trainer", "apf:lr=1"], "a policy with a trainer"],
                         [["--trainer", "sb3_ppo:lr=1", "--trainer", "sb3_ppo:n_steps=8"], "given twice"],
                         [["--trainer", "sb3_ppo:device=cpu"], "--device"],
                         [["--trainer", "dqn:lr=0.1"], "not among --policy"]):
        with pytest.raises(SystemExit) as exc:
            crowd_args.parse_args(["--policy", "sb3_ppo", *argv])
        assert exc.value.code == 2 and needle in capsys.readouterr().err
