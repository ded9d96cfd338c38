"""Stable-Baselines3 + SuperSuit: the vector env, the policy adapter and the runnable example."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("supersuit")
pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402

from policies.common import rollout  # noqa: E402
from policies.sb3 import SB3Policy, load_sb3_policy, quiet_logger, sb3_vec_env  # noqa: E402
from swarmpqa import parallel_env  # noqa: E402
from swarmpqa.policy import make_policy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _make_env():
    return parallel_env(n_agents=3, obstacle_density=0.1, max_steps=30)


def test_vector_env_has_one_sub_env_per_robot_and_copy_and_seeds_resets():
    vec = sb3_vec_env(_make_env, num_vec_envs=2)
    assert vec.num_envs == 6 and vec.observation_space.shape == (40,)
    vec.seed(3)
    first = vec.reset()
    vec.seed(3)
    assert np.array_equal(first, vec.reset())
    dones_seen = 0
    for _ in range(40):  # past max_steps + 1: every copy ends and auto-resets
        obs, rew, dones, infos = vec.step(np.zeros(6, dtype=np.int64))
        assert obs.shape == (6, 40) and rew.shape == (6,)
        dones_seen += int(dones.sum())
    assert dones_seen >= 6  # all robots of both copies flagged done together at episode end
    vec.close()
    with pytest.raises(ValueError, match="num_vec_envs"):
        sb3_vec_env(_make_env, num_vec_envs=0)


def test_trained_ppo_as_a_swarm_policy_round_trips(tmp_path):
    vec = sb3_vec_env(_make_env, num_vec_envs=1)
    model = PPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [32]})
    model.set_logger(quiet_logger())
    model.learn(192)
    env = _make_env()
    obs, _ = env.reset(seed=0)
    policy = SB3Policy(model.policy, seed=0, env=env)
    probs = policy.probabilities(obs)
    assert all(np.isclose(p.sum(), 1.0) for p in probs.values())
    policy.train(False)
    assert policy.act(obs) == {a: int(np.argmax(p)) for a, p in probs.items()}
    policy.save(tmp_path / "policy")
    model.save(str(tmp_path / "ppo.zip"))
    with pytest.raises(ValueError, match="trusted=True"):  # an SB3 zip is a pickle: never opened by default
        make_policy("sb3_ppo", env, seed=0, path=tmp_path / "ppo.zip")
    with pytest.warns(UserWarning, match="arbitrary code"):
        from_zip = make_policy("sb3_ppo", env, seed=0, path=tmp_path / "ppo.zip", trusted=True)
    loaded = make_policy("sb3_ppo", env, seed=0, path=tmp_path / "policy")  # weights only
    for p in (from_zip, loaded):
        assert all(np.allclose(p.probabilities(obs)[a], probs[a], atol=1e-6) for a in obs)
    assert [f.name for f in (tmp_path / "policy").iterdir()] == ["sb3_policy.0.ckpt"]
    with pytest.raises(ValueError, match="no intact checkpoint"):
        load_sb3_policy(tmp_path / "missing")
    assert rollout(env, loaded, episodes=1, seed=1)[0]["steps"] >= 1


def test_fresh_policy_is_seeded_and_leaves_the_global_rng_alone():
    import torch

    env = _make_env()
    obs, _ = env.reset(seed=0)
    state = torch.random.get_rng_state()
    a, b = (make_policy("sb3_ppo", env, seed=5, net_arch=[16]) for _ in range(2))
    assert torch.equal(torch.random.get_rng_state(), state)
    assert all(np.allclose(a.probabilities(obs)[k], b.probabilities(obs)[k]) for k in obs)
    assert [a.act(obs) for _ in range(5)] == [b.act(obs) for _ in range(5)]


@pytest.mark.slow
def test_example_runs_as_a_new_user_would(tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-m", "examples.sb3_ppo", "--quick", "--out", str(tmp_path)],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-2000:]
    result = json.loads((tmp_path / "eval.json").read_text())
    assert result["timesteps"] >= 2048
    for name in ("ppo", "random"):
        assert 0.0 <= result[name]["success"] <= 1.0
    assert (tmp_path / "ppo.zip").exists() and (tmp_path / "policy" / "sb3_policy.0.ckpt").exists()
    assert "greedy evaluation" in res.stdout
    assert result["provenance"]["stable-baselines3"] and result["args"]["hidden"] == [64, 64]


@pytest.mark.parametrize("flags, field", [(["--hidden", "0"], r"hidden\[0\]"), (["--lr", "nan"], "lr"),
                                          (["--density", "2"], r"world\.obstacle_density"),
                                          (["--agents", "0"], "agents"), (["--device", "toaster"], "device")])
def test_example_refuses_bad_flags_before_training(flags, field, capsys):
    from examples.sb3_ppo import parse

    with pytest.raises(SystemExit) as err:
        parse(["--quick", *flags])
    assert err.value.code == 2
    assert re.search(f"error: {field}", capsys.readouterr().err)


def test_fresh_policy_sizes_and_devices_checked_before_allocation():
    env = _make_env()
    with pytest.raises(ValueError, match="weights between its layers"):
        make_policy("sb3_ppo", env, net_arch=[65_536, 65_536])
    with pytest.raises(ValueError, match=r"sb3.net_arch\['pi'\]\[0\]"):
        make_policy("sb3_ppo", env, net_arch={"pi": [0], "vf": [8]})
    with pytest.raises(ValueError, match="sb3.device 'toaster'"):
        make_policy("sb3_ppo", env, device="toaster")
