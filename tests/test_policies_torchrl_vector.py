"""The batched env as a TorchRL EnvBase and a BenchMARL task: TorchRL's spec check, resets, equality, MAPPO."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from torchrl.envs.utils import check_env_specs  # noqa: E402

import swarmpqa  # noqa: E402
from policies.torchrl_vector import torchrl_vector_env  # noqa: E402

OPTS = dict(n_agents=3, obstacle_density=0.2, max_steps=25)


def test_specs_pass_torchrl_check():
    env = torchrl_vector_env(4, seed=0, **OPTS)
    check_env_specs(env, seed=0)
    assert env.batch_size == torch.Size([4])
    assert env.group_map == {"agents": ["robot_0", "robot_1", "robot_2"]}
    assert env.full_action_spec["agents", "action"].shape == (4, 3)


def test_rollout_resets_finished_worlds_and_keeps_agent_dones():
    env = torchrl_vector_env(3, seed=1, **OPTS)
    td = env.rollout(80, break_when_any_done=False)
    nxt = td["next"]
    agent_done = nxt["agents", "done"].squeeze(-1)  # (3, T, 3)
    world_done = nxt["done"].squeeze(-1)  # (3, T)
    assert world_done.any(dim=1).all()  # every world ended at least once (max_steps 25 < 80)
    assert torch.equal(world_done, agent_done.all(-1))
    # a robot stays done until its world ends, and its reward and observation are zero meanwhile
    for w in range(3):
        for t in range(79):
            if world_done[w, t]:
                continue
            was = agent_done[w, t]
            assert agent_done[w, t + 1][was].all()
            assert not nxt["agents", "reward"][w, t + 1][was].any()
            assert not nxt["agents", "observation"][w, t + 1][was].any()


def test_steps_equal_the_vector_env():
    env = torchrl_vector_env(2, seed=3, **OPTS)
    venv = swarmpqa.vector_env(2, autoreset=False, **OPTS)
    td = env.reset()
    obs, _ = venv.reset(seed=3)
    np.testing.assert_array_equal(td["agents", "observation"].numpy(), obs)
    rng = np.random.default_rng(0)
    for _ in range(15):
        a = rng.integers(6, size=(2, 3))
        td["agents", "action"] = torch.as_tensor(a)
        out = env.step(td)["next"]
        obs, rew, *_ = venv.step(a)
        np.testing.assert_array_equal(out["agents", "observation"].numpy(), obs)
        np.testing.assert_allclose(out["agents", "reward"].squeeze(-1).numpy(), rew, rtol=1e-6)
        td = out


@pytest.mark.slow
def test_benchmarl_mappo_trains_on_the_vector_task(tmp_path):
    pytest.importorskip("benchmarl")
    from examples.benchmarl_mappo import Args, train
    from policies.benchmarl_task import SwarmVectorTask
    from policies.torchrl_mappo import MAPPOPolicy

    with pytest.raises(ValueError, match="obstacle_densit"):
        SwarmVectorTask.from_options(obstacle_densities=0.1)
    args = Args(agents=3, max_steps=30, frames=240, frames_per_batch=120, hidden=(16,), eval_episodes=1,
                vector=True, n_envs=4)
    experiment = train(args, tmp_path)
    assert experiment.total_frames == 240
    assert experiment.test_env.batch_size == torch.Size([10])  # BenchMARL builds it with evaluation_episodes worlds
    assert experiment.env_func().batch_size == torch.Size([4])
    env = swarmpqa.parallel_env(n_agents=3, obstacle_density=0.1, max_steps=30)
    policy = MAPPOPolicy.from_benchmarl(experiment, env, seed=0)
    obs, _ = env.reset(seed=0)
    assert set(policy.act(obs)) == set(obs)
