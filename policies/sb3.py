"""Stable-Baselines3 with SuperSuit: parameter-shared PPO on the swarm, and its policy as a swarm Policy.

SB3 trains single-agent algorithms on a vector env. SuperSuit turns the parallel swarm env into one:
every robot becomes one sub-env of the vector, so one PPO network is shared by all robots::

    vec = sb3_vec_env(lambda: parallel_env(n_agents=4), num_vec_envs=2)
    model = PPO("MlpPolicy", vec, seed=0)        # 4 robots x 2 env copies = 8 sub-envs
    model.learn(20_000)
    policy = SB3Policy(model.policy, seed=0)      # a swarmpqa Policy: evaluate it in any study

Robots that finish early would leave the vector with a hole, so the env is padded first with
SuperSuit's ``black_death_v3`` (see :func:`policies.adapters.padded`): a finished robot sees zeros and
gets reward 0 until the episode ends. :class:`SeededSB3VecEnv` adds the ``seed()`` that SB3 >= 2 calls
(SuperSuit's own SB3 wrapper forwards it to a ``ConcatVecEnv`` that has none). Needs the ``sb3`` extra.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import supersuit as ss
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from policies.adapters import padded
from policies.common import check_seed, live_only, stack
from swarmpqa.policy import PolicyBase


class SeededSB3VecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 vector wrapper with a working ``seed``: the seed goes to the next ``reset``."""

    def __init__(self, venv: Any) -> None:
        super().__init__(venv)
        self._next_seed: int | None = None

    def seed(self, seed: int | None = None) -> list[int | None]:
        self._next_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self, seed: int | None = None, options: dict | None = None) -> np.ndarray:
        seed = seed if seed is not None else self._next_seed
        self._next_seed = None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations


def sb3_vec_env(make_env: Callable[[], Any], num_vec_envs: int = 1) -> SeededSB3VecEnv:
    """``num_vec_envs`` padded copies of ``make_env()`` as one SB3 vector env (n_agents x copies)."""
    if not isinstance(num_vec_envs, int) or num_vec_envs < 1:
        raise ValueError(f"num_vec_envs must be an int >= 1, got {num_vec_envs!r}")
    vec = ss.pettingzoo_env_to_vec_env_v1(padded(make_env()))
    return SeededSB3VecEnv(ss.concat_vec_envs_v1(vec, num_vec_envs, num_cpus=0, base_class="gymnasium"))


class SB3Policy(PolicyBase):
    """A (trained) SB3 actor-critic policy driving every live robot, one shared network.

    Actions come from the policy's action distribution: its mode in evaluation (``train(False)``),
    a draw with this object's own ``numpy`` generator in training mode (so no torch RNG is used).
    ``learn`` is a no-op: train with SB3 (``experiments/sb3_ppo.py``) and wrap the result.
    """

    FILE = "sb3_policy.zip"

    def __init__(self, policy: ActorCriticPolicy, seed: int | None = None, env: Any = None) -> None:
        if not isinstance(policy, ActorCriticPolicy):
            raise ValueError(f"policy must be an SB3 ActorCriticPolicy, got {type(policy).__name__}")
        self.policy, self.env = policy, env
        self.policy.set_training_mode(False)
        self.seed(seed)

    def seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(check_seed(seed))

    def probabilities(self, observations: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Action probabilities per agent, ``agent -> (n_actions,)``."""
        names, obs = stack(observations)
        if not names:
            return {}
        with torch.no_grad():
            x = torch.as_tensor(obs, device=self.policy.device)
            probs = self.policy.get_distribution(x).distribution.probs.cpu().numpy()
        return dict(zip(names, probs.astype(np.float64)))

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> dict[str, int]:
        probs = self.probabilities(live_only(self.env, observations))
        if not self.training:
            return {a: int(np.argmax(p)) for a, p in probs.items()}
        return {a: int(self._rng.choice(len(p), p=p / p.sum())) for a, p in probs.items()}

    def save(self, path: str | Path) -> None:
        folder = Path(path)
        folder.mkdir(parents=True, exist_ok=True)
        self.policy.save(str(folder / self.FILE))
        (folder / "sb3_policy.json").write_text(json.dumps({"policy": "sb3_ppo"}))

    def load(self, path: str | Path) -> None:
        self.policy = load_sb3_policy(path, device=self.policy.device)
        self.policy.set_training_mode(False)


def load_sb3_policy(path: str | Path, device: str | torch.device = "cpu") -> ActorCriticPolicy:
    """An SB3 policy from a folder written by :meth:`SB3Policy.save` or a PPO ``.zip`` of ``model.save``."""
    p = Path(path)
    try:
        if p.is_dir():
            return ActorCriticPolicy.load(str(p / SB3Policy.FILE), device=device)
        return PPO.load(str(p), device=device).policy
    except Exception as err:  # missing, truncated or foreign files all mean the same to the caller
        raise ValueError(f"cannot read an SB3 policy from {str(p)!r}: {err}") from err


def make(env: Any, seed: int | None = None, path: str | Path | None = None, device: str = "cpu",
         **policy_kwargs: Any) -> SB3Policy:
    """An :class:`SB3Policy` for ``env``: loaded from ``path`` or, without it, untrained (fresh weights).

    ``policy_kwargs`` go to SB3's ``ActorCriticPolicy`` (e.g. ``net_arch=[64, 64]``) for a fresh one;
    its initial weights are drawn under ``seed`` without touching the global torch RNG.
    """
    if path is not None:
        if policy_kwargs:
            raise ValueError(f"options {sorted(policy_kwargs)} apply only to a fresh policy, not with path")
        return SB3Policy(load_sb3_policy(path, device=device), seed=seed, env=env)
    agent = env.possible_agents[0]
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0 if seed is None else check_seed(seed))
        policy = ActorCriticPolicy(env.observation_space(agent), env.action_space(agent),
                                   lambda _: 3e-4, **policy_kwargs).to(device)
    return SB3Policy(policy, seed=seed, env=env)
