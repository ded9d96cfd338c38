"""Stable-Baselines3 PPO on the batched env: one network shared by every robot of every world.

:class:`policies.sb3_vector.SwarmSB3VecEnv` turns the batched env's ``num_envs x n_agents`` robots into
SB3 sub-envs (a finished robot's slot reads zeros until its world resets), and SB3's ``PPO`` trains on
them. Each update is one ``PPO.learn`` call of exactly one rollout (``n_steps`` steps of every slot)
and its ``n_epochs`` passes, so the loop can report after every update and stop at the budget.

:func:`train` is the trainer of :mod:`policies.training` for ``"sb3_ppo"``; :class:`PPOTrainConfig`
holds its hyper-parameters (every field an option of ``train``). The snapshot is
:class:`policies.sb3.SB3Policy` around a copy of the network.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from stable_baselines3 import PPO

from policies.common import layer_widths
from policies.qnet import pick_device
from policies.sb3 import SB3Policy, clone_policy, quiet_logger
from policies.sb3_vector import SwarmSB3VecEnv
from policies.training import Session, Snapshot
from swarmpqa import validation as check


@dataclass(frozen=True)
class PPOTrainConfig:
    """Hyper-parameters of :func:`train` (SB3's names; ``n_steps`` per robot slot and rollout)."""

    n_steps: int = 64
    batch_size: int = 256
    n_epochs: int = 4
    hidden: tuple[int, ...] = (64, 64)
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    device: str = "cpu"

    def __post_init__(self) -> None:
        check.each(self, "sb3_ppo", ("n_steps", "n_epochs"), check.integer, lo=1)
        check.each(self, "sb3_ppo", ("batch_size",), check.integer, lo=2)
        check.each(self, "sb3_ppo", ("hidden",), layer_widths)
        check.each(self, "sb3_ppo", ("lr", "clip_range"), check.number, lo=0, lo_open=True)
        check.each(self, "sb3_ppo", ("gamma", "gae_lambda"), check.number, lo=0, hi=1)
        check.each(self, "sb3_ppo", ("ent_coef",), check.number, lo=0)
        pick_device(self.device, "sb3_ppo.device")  # refuses a device this build or machine lacks

    @classmethod
    def from_options(cls, options: dict[str, Any]) -> PPOTrainConfig:
        return check.from_options(cls, "sb3_ppo", options)


def config_for(budget: int, num_envs: int, n_agents: int, **options: Any) -> PPOTrainConfig:
    """The :class:`PPOTrainConfig` :func:`train` resolves ``options`` to (the same for every budget and batch: the
    registry's ``trainer_config``)."""
    return PPOTrainConfig.from_options(dict(options))


def train(session: Session, seed: int, **options: Any) -> Snapshot:
    """Train PPO on ``session.env`` (a batched env with autoreset) until the budget is spent."""
    cfg = PPOTrainConfig.from_options(options)
    vec = SwarmSB3VecEnv(venv=session.env)
    rollout = cfg.n_steps * vec.num_envs
    # seed=None: SB3 would reseed the env (new maps) and the global generators; train() has seeded those
    model = PPO("MlpPolicy", vec, n_steps=cfg.n_steps, batch_size=min(cfg.batch_size, rollout), n_epochs=cfg.n_epochs,
                learning_rate=cfg.lr, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
                ent_coef=cfg.ent_coef, seed=None, device=pick_device(cfg.device, "sb3_ppo.device"), verbose=0,
                policy_kwargs={"net_arch": list(cfg.hidden)})
    model.set_logger(quiet_logger())

    def snapshot(target_env: Any) -> SB3Policy:
        return SB3Policy(clone_policy(model.policy).to("cpu"), seed=seed, env=target_env)  # evaluated on the CPU

    session.report(snapshot)
    while not session.done:
        model.learn(total_timesteps=rollout, reset_num_timesteps=False)
        session.report(snapshot)
    return snapshot
