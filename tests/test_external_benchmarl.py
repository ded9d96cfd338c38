"""BenchMARL / TorchRL: the TorchRL env, the BenchMARL task, the MAPPO adapter and the example."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")
pytest.importorskip("supersuit")

from tensordict import TensorDict  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from policies.torchrl_mappo import MAPPOPolicy, load_actor, torchrl_env  # noqa: E402
from swarmpqa import parallel_env  # noqa: E402
from swarmpqa.policy import make_policy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_torchrl_env_specs_and_rollout():
    env = torchrl_env(seed=0, n_agents=3, obstacle_density=0.1, max_steps=20)
    check_env_specs(env)
    assert env.group_map == {"agents": ["robot_0", "robot_1", "robot_2"]}
    td = env.rollout(100)
    assert td["agents", "observation"].shape[1:] == (3, 40)
    assert 1 <= td.shape[0] <= 21 and bool(td["next", "done"][-1])
    assert set(td["next", "agents", "info"].keys()) >= {"success", "collision", "task"}


def test_fresh_actor_is_seeded_and_round_trips(tmp_path):
    env = parallel_env(n_agents=3, obstacle_density=0.0)
    obs, _ = env.reset(seed=0)
    state = torch.random.get_rng_state()
    a, b = (make_policy("mappo", env, seed=2, hidden=(16,)) for _ in range(2))
    assert torch.equal(torch.random.get_rng_state(), state)
    la = a.logits(obs)
    assert all(np.allclose(la[k], b.logits(obs)[k]) for k in obs)
    a.save(tmp_path)
    c = make_policy("mappo", env, seed=0, path=tmp_path)
    assert all(np.allclose(la[k], c.logits(obs)[k]) for k in obs)
    c.train(False)
    assert c.act(obs) == {k: int(np.argmax(v)) for k, v in la.items()}
    with pytest.raises(ValueError, match="agents"):
        load_actor(tmp_path, ["robot_0", "robot_1"])
    with pytest.raises(ValueError, match="cannot read"):
        load_actor(tmp_path / "missing", ["robot_0"])


def test_benchmarl_mappo_trains_and_exports_the_same_actor(tmp_path):
    pytest.importorskip("benchmarl")
    from examples.benchmarl_mappo import Args, train
    from policies.benchmarl_task import SwarmTask

    with pytest.raises(ValueError, match="obstacle_densit"):
        SwarmTask.from_options(obstacle_densities=0.1)
    args = Args(agents=3, max_steps=30, frames=200, frames_per_batch=200, hidden=(16,), eval_episodes=1)
    experiment = train(args, tmp_path)
    env = parallel_env(n_agents=3, obstacle_density=0.1, max_steps=30)
    obs, _ = env.reset(seed=0)
    policy = MAPPOPolicy.from_benchmarl(experiment, env, seed=0)
    x = torch.stack([torch.as_tensor(obs[a]) for a in env.possible_agents])
    with torch.no_grad():
        ref = experiment.policy(TensorDict({("agents", "observation"): x}, batch_size=[]))["agents", "logits"]
    mine = policy.logits(obs)
    assert all(np.allclose(mine[a], ref[i].numpy(), atol=1e-5) for i, a in enumerate(env.possible_agents))


@pytest.mark.slow
@pytest.mark.parametrize("flags", [[], ["--vector", "--n-envs", "2"]])
def test_example_runs_as_a_new_user_would(tmp_path, flags):
    pytest.importorskip("benchmarl")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-m", "examples.benchmarl_mappo", "--quick", "--out", str(tmp_path),
                          *flags],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-2000:]
    result = json.loads((tmp_path / "eval.json").read_text())
    assert result["frames"] == 400
    for name in ("mappo", "random"):
        assert 0.0 <= result[name]["success"] <= 1.0
    assert (tmp_path / "policy" / "mappo.0.ckpt").exists()  # the weights-only checkpoint format
    assert "greedy evaluation" in res.stdout
    assert result["provenance"]["torchrl"] and result["args"]["vector"] == bool(flags)


def test_example_refuses_bad_flags_before_training(capsys):
    from examples.benchmarl_mappo import parse

    for flags, field in ((["--frames", "10"], "frames"), (["--hidden", "8", "-1"], r"hidden\[1\]"),
                         (["--n-envs", "0"], "n-envs")):
        with pytest.raises(SystemExit):
            parse(flags if flags[0] == "--frames" else ["--quick", *flags])  # --quick sets the frames
        assert re.search(f"error: {field}", capsys.readouterr().err), flags
