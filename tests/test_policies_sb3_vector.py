"""The batched env as an SB3 VecEnv of robot slots: SB3's own checks, per-robot episodes, PPO on it."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.utils import check_for_correct_spaces  # noqa: E402
from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor  # noqa: E402

import swarmpqa  # noqa: E402
from policies.sb3 import quiet_logger  # noqa: E402
from policies.sb3_vector import SwarmSB3VecEnv  # noqa: E402

OPTS = dict(obstacle_density=0.2, max_steps=30)


def test_slots_follow_the_vector_env_with_per_robot_episodes():
    vec = SwarmSB3VecEnv(num_envs=2, n_agents=3, **OPTS)
    venv = swarmpqa.vector_env(2, n_agents=3, **OPTS)
    vec.seed(5)
    obs = vec.reset()
    ref, _ = venv.reset(seed=5)
    np.testing.assert_array_equal(obs, ref.reshape(6, -1))
    rng = np.random.default_rng(1)
    dones = 0
    for _ in range(70):
        a = rng.integers(6, size=6)
        vec.step_async(a)
        obs, rew, done, infos = vec.step_wait()
        r_obs, r_rew, r_term, r_trunc, r_infos = venv.step(a.reshape(2, 3))
        np.testing.assert_array_equal(done, (r_term | r_trunc).reshape(-1))
        np.testing.assert_allclose(rew, r_rew.reshape(-1), rtol=1e-6)
        for k in np.flatnonzero(done):
            w, i = divmod(int(k), 3)
            last = r_infos["final_obs"][w, i] if r_infos["_final_obs"][w] else r_obs[w, i]
            np.testing.assert_array_equal(infos[k]["terminal_observation"], last)
            assert infos[k]["TimeLimit.truncated"] == bool(r_trunc[w, i] and not r_term[w, i])
            if not r_infos["_final_obs"][w]:
                assert not obs[k].any()  # padding until the world resets
        dones += int(done.sum())
    assert dones > 0 and vec.num_envs == 6


def test_sb3_checks_and_ppo_learn():
    """SB3's ``check_env`` is for one ``gym.Env``; for a VecEnv SB3 offers its space and NaN checks."""
    vec = SwarmSB3VecEnv(num_envs=2, n_agents=2, **OPTS)
    check_for_correct_spaces(vec, vec.venv.single_observation_space, vec.venv.single_action_space)
    model = PPO("MlpPolicy", VecMonitor(VecCheckNan(vec, raise_exception=True)), n_steps=32, batch_size=64,
                n_epochs=1, seed=0, verbose=0)
    model.set_logger(quiet_logger())
    model.learn(256)
    assert model.num_timesteps >= 256
    assert vec.get_attr("n_agents") == [2] * 4 and vec.env_is_wrapped(VecMonitor) == [False] * 4


def test_seeded_resets_repeat():
    a, b = (SwarmSB3VecEnv(num_envs=2, n_agents=2, **OPTS) for _ in range(2))
    assert a.seed(3) == [3, 3, 4, 4]
    b.seed(3)
    np.testing.assert_array_equal(a.reset(), b.reset())
