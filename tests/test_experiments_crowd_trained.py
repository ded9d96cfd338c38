"""Deep policies trained inside the crowd study: a run trains on the run's map and task stream, is
evaluated at its agent-step points on the layered learner's held-out tasks, saves its final policy, and
``--policy NAME:PATH`` evaluates that checkpoint to the trained run's final greedy result."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from experiments import files
from experiments.crowd.evaluation import without_timings
from experiments.crowd.run import run_crowd
from experiments.crowd.spec import CrowdSpec, run_seeds, training_tasks
from experiments.episodes import ROBOT_FIELDS

pytest.importorskip("torch")
NEEDS = {"mappo": "torchrl", "sb3_ppo": "stable_baselines3", "dqn": "torch"}
BASE = {"scenario": "random", "density": 0.1, "n_agents": 2, "seed": 0, "eval_episodes": 2, "max_steps": 40}


def _spec(policy, **kw):
    return CrowdSpec(**{"policy": policy, "strategy": "-", **BASE, "train_periods": 0, "train_steps": 600,
                        "eval_every_steps": 200, "train_worlds": 2, **kw})


def _eval_rows(result, point=None):
    rows = [r for r in result["tables"]["robots"] if r["phase"] == "eval"]
    last = max(r["point"] for r in rows) if point is None else point
    skip = ("point", "period", "agent_steps")
    return files.json_ready([{k: v for k, v in r.items() if k not in skip} for r in rows if r["point"] == last])


@pytest.mark.parametrize("policy", list(NEEDS))
def test_a_trained_run_evaluates_at_its_points_and_its_checkpoint_evaluates_the_same(policy, tmp_path):
    pytest.importorskip(NEEDS[policy])
    spec = _spec(policy, record=True)
    res = run_crowd(spec, out_dir=tmp_path)
    points = spec.eval_points()
    assert points == [0, 200, 400, 600]
    progress = res["tables"]["progress"]
    assert [p["point"] for p in progress] == list(range(len(points)))
    assert all(p["agent_steps"] >= at for p, at in zip(progress, points)) and progress[0]["agent_steps"] == 0
    assert [p["train_seconds"] for p in progress] == sorted(p["train_seconds"] for p in progress)
    evals = [r for r in res["tables"]["robots"] if r["phase"] == "eval"]
    assert len(evals) == len(points) * spec.eval_episodes * spec.n_agents
    train = [r for r in res["tables"]["robots"] if r["phase"] == "train"]
    assert train and res["training"]["periods"] > 0 and res["replay"]["actions"]
    assert res["heldout"] == {"eval_tasks": 2, "seen_in_training": 0}
    # the saved policy, evaluated with no training, flies the held-out tasks exactly as the trained one did last
    folder = tmp_path / res["checkpoint"]
    loaded = run_crowd(CrowdSpec(policy, "-", **BASE, train_periods=0, checkpoint=str(folder)))
    assert [p["point"] for p in loaded["tables"]["progress"]] == [0]
    assert _eval_rows(loaded) == _eval_rows(res)
    assert {r["phase"] for r in loaded["tables"]["robots"]} == {"eval"}


def test_a_trained_run_is_a_function_of_its_spec_but_its_seconds():
    pytest.importorskip("stable_baselines3")
    spec = _spec("sb3_ppo", train_steps=300, eval_every_steps=150)
    a, b = run_crowd(spec), run_crowd(spec)
    assert files.json_ready(without_timings(a)) == files.json_ready(without_timings(b))


def test_deep_policies_train_on_the_layered_learners_tasks_in_order():
    layered = CrowdSpec("layered", "pqa", **BASE, train_periods=5)
    stream = training_tasks(_spec("dqn"))
    assert [next(stream) for _ in range(5)] == run_seeds(layered)["train"]
    assert run_seeds(_spec("dqn"))["eval"] == run_seeds(layered)["eval"]  # the same held-out tasks
    assert _spec("dqn").method == "dqn" and CrowdSpec("dqn", "-", **BASE, train_periods=0,
                                                      checkpoint="/x/ck").method == "dqn:ck"


@pytest.mark.parametrize("kw,field", [
    ({"train_steps": 0}, "train_steps"), ({"eval_every_steps": 0}, "eval_every_steps"),
    ({"train_worlds": 0}, "train_worlds"), ({"train_periods": 3}, "train_periods"),
])
def test_trained_specs_need_their_budget(kw, field):
    with pytest.raises(ValueError, match=field):
        _spec("dqn", **kw)
    with pytest.raises(ValueError, match="train_steps"):
        CrowdSpec("layered", "pqa", **BASE, train_periods=2, train_steps=100)
    with pytest.raises(ValueError, match="checkpoint"):
        CrowdSpec("apf", "-", **BASE, train_periods=0, checkpoint="/x")


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "experiments.crowd", "--quick", "--agents", "2", "--densities",
                           "0.1", "--scenario", "random", "--no-progress", "--no-gif", "--workers", "2", *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_the_study_trains_mappo_sb3_ppo_and_dqn_and_reloads_them_by_name_and_path(tmp_path):
    for mod in NEEDS.values():
        pytest.importorskip(mod)
    res = _cli("--policy", "layered,mappo,sb3_ppo,dqn", "--out", str(tmp_path / "trained"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    trained = tmp_path / "trained"
    folders = sorted((trained / "checkpoints").iterdir())
    assert [f.name.split("-")[0] for f in folders] == ["dqn", "mappo", "sb3_ppo"]
    for name in ("learning_experience.png", "progress.csv", "eval_curve.csv"):
        assert (trained / name).exists()
    curve = files.read_csv(trained / "eval_curve.csv")
    assert {r["method"] for r in curve} == {"layered:pqa", "layered:ra", "mappo", "sb3_ppo", "dqn"}
    assert all(r["agent_steps"] != "" and r["train_seconds"] != "" for r in curve)
    res = _cli("--policy", ",".join(f"{f.name.split('-')[0]}:{f}" for f in folders), "--out",
               str(tmp_path / "loaded"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert not (tmp_path / "loaded" / "checkpoints").exists()
    summary = (tmp_path / "loaded" / "summary.md").read_text()
    assert summary.count("was trained on") == 3 and "the setting it flies here" in summary

    def final(path, method):
        rows = [r for r in files.read_csv(path / "robots.csv") if r["phase"] == "eval" and r["method"] == method]
        last = max(int(r["point"]) for r in rows)
        keep = ("seed", "episode", "robot", *ROBOT_FIELDS, "contacts_obstacle", "contacts_wall", "contacts_robot",
                "return")
        return [{k: r[k] for k in keep} for r in rows if int(r["point"]) == last]

    for f in folders:
        name = f.name.split("-")[0]
        assert final(tmp_path / "loaded", f"{name}:{f.name}") == final(trained, name)


def test_a_masked_trained_run_trains_the_same_network_and_flies_it_behind_the_shield():
    bare, masked = run_crowd(_spec("dqn")), run_crowd(_spec("dqn", mask="shield"))
    # the same training (the trainer trains bare) ...
    assert [r for r in bare["tables"]["robots"] if r["phase"] == "train"] == \
        [r for r in masked["tables"]["robots"] if r["phase"] == "train"]
    # ... and its untrained evaluation differs only where the shield stepped in
    assert _eval_rows(bare, 0) != _eval_rows(masked, 0)
