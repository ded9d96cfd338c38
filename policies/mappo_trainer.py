"""MAPPO on the batched env with TorchRL: a shared decentralised actor, a shared centralised critic.

The recipe is TorchRL's multi-agent PPO (the one BenchMARL's MAPPO runs): a ``Collector`` gathers
``steps_per_batch`` steps of every world from :class:`policies.torchrl_vector.SwarmTorchRLEnv` (all robots in
the group ``"agents"``), GAE computes advantages from the critic, and ``ClipPPOLoss`` takes
``epochs`` passes of minibatches over the batch. The actor is a parameter-shared ``MultiAgentMLP``
that sees one robot's observation (what :class:`policies.torchrl_mappo.MAPPOPolicy` flies); the critic
is a parameter-shared, centralised ``MultiAgentMLP`` that sees every robot's (``centralised_critic=False``:
each robot's own, which is IPPO). A finished robot's slot (zeros, reward 0, ``done``) stays in the batch
until its world resets, as with BenchMARL's black death. ``device`` is where the networks train (the
snapshots fly on the CPU).

:func:`train` is the trainer of :mod:`policies.training` for ``"mappo"``; :class:`MAPPOTrainConfig`
holds its hyper-parameters (every field an option of ``train``).
"""

from __future__ import annotations

import copy
import logging
import warnings
from dataclasses import dataclass
from typing import Any

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data.replay_buffers import ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.data.replay_buffers.storages import LazyTensorStorage
from torchrl.modules import MultiAgentMLP, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from policies.common import agent_names, layer_widths
from policies.qnet import pick_device
from policies.torchrl_mappo import MAPPOPolicy
from policies.torchrl_vector import GROUP, SwarmTorchRLEnv
from policies.training import Session, Snapshot
from swarmpqa import validation as check

CRITIC_LOSSES = ("smooth_l1", "l2", "l1")
INITS = ("default", "orthogonal")


@dataclass(frozen=True)
class MAPPOTrainConfig:
    """Hyper-parameters of :func:`train`: ``steps_per_batch`` steps of the batched env per collection (so
    ``steps_per_batch x num_envs`` world-steps, TorchRL's frames), ``minibatch_size`` in world-steps (each
    with every robot of its world)."""

    steps_per_batch: int = 64
    epochs: int = 4
    minibatch_size: int = 64
    hidden: tuple[int, ...] = (64, 64)
    lr: float = 3e-4
    gamma: float = 0.99
    lmbda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.01
    max_grad_norm: float = 1.0
    normalize_advantage: bool = False
    centralised_critic: bool = True
    critic_loss: str = "smooth_l1"  # or "l2" (SB3's), "l1"
    critic_coef: float = 1.0
    mask_finished: bool = True  # leave the padding of finished robots (until their world resets) out of the loss
    init: str = "default"  # or "orthogonal": SB3's (hidden layers gain sqrt 2, the policy head 0.01, the value head 1)
    device: str = "cpu"

    def __post_init__(self) -> None:
        check.each(self, "mappo", ("steps_per_batch", "epochs", "minibatch_size"), check.integer, lo=1)
        check.each(self, "mappo", ("hidden",), layer_widths)
        check.each(self, "mappo", ("lr", "clip_epsilon", "max_grad_norm", "critic_coef"), check.number, lo=0,
                   lo_open=True)
        check.each(self, "mappo", ("gamma", "lmbda"), check.number, lo=0, hi=1)
        check.each(self, "mappo", ("entropy_coef",), check.number, lo=0)
        check.each(self, "mappo", ("critic_loss",), check.choice, options=CRITIC_LOSSES)
        check.each(self, "mappo", ("init",), check.choice, options=INITS)
        check.each(self, "mappo", ("normalize_advantage", "centralised_critic", "mask_finished"), check.boolean)
        pick_device(self.device, "mappo.device")  # refuses a device this build or machine lacks

    @classmethod
    def from_options(cls, options: dict[str, Any]) -> MAPPOTrainConfig:
        return check.from_options(cls, "mappo", options)


def _masked_mean(losses: torch.Tensor, sample: Any, mask_finished: bool) -> torch.Tensor:
    """The mean of the per-robot ``losses`` ``(B, N)`` over the robots that acted (``mask_finished``: a robot
    whose period had ended before the step is padding until its world resets), else over every slot."""
    if not mask_finished:
        return losses.mean()
    acted = (~sample.get((GROUP, "done"))).reshape(losses.shape).to(losses.dtype)
    return (losses * acted).sum() / acted.sum().clamp(min=1.0)


def _orthogonal(net: MultiAgentMLP, head_gain: float) -> None:
    """SB3's initialisation of an MLP: orthogonal weights, gain sqrt(2) in the hidden layers and
    ``head_gain`` in the last one, zero biases (on the MLP's parameters, ``net.params``: TorchRL keeps its
    modules on the meta device)."""
    layers = sorted({key[0] for key in net.params.keys(True, True)}, key=int)
    with torch.no_grad():
        for k, name in enumerate(layers):
            nn.init.orthogonal_(net.params[name, "weight"], gain=head_gain if k == len(layers) - 1 else 2**0.5)
            nn.init.zeros_(net.params[name, "bias"])


def _mlp(inputs: int, outputs: int, n_agents: int, hidden: tuple[int, ...], centralised: bool) -> MultiAgentMLP:
    return MultiAgentMLP(n_agent_inputs=inputs, n_agent_outputs=outputs, n_agents=n_agents, centralized=centralised,
                         share_params=True, num_cells=list(hidden), activation_class=nn.Tanh)


def config_for(budget: int, num_envs: int, n_agents: int, **options: Any) -> MAPPOTrainConfig:
    """The :class:`MAPPOTrainConfig` :func:`train` resolves ``options`` to (the same for every budget and batch: the
    registry's ``trainer_config``)."""
    return MAPPOTrainConfig.from_options(dict(options))


def _ppo_loss(env: Any, cfg: MAPPOTrainConfig, device: Any) -> tuple[nn.Module, Any, ClipPPOLoss]:
    """The shared actor (its MLP and TorchRL's probabilistic actor) and the clipped PPO loss with its
    critic and GAE, per ``cfg``, for the robots of ``env``."""
    n, dim = env.n_agents, env.venv.single_observation_space.shape[0]
    actor_net = _mlp(dim, int(env.venv.single_action_space.n), n, cfg.hidden, centralised=False).to(device)
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "logits")]),
        spec=env.full_action_spec[GROUP, "action"], in_keys=[(GROUP, "logits")], out_keys=[(GROUP, "action")],
        distribution_class=torch.distributions.Categorical, return_log_prob=True,
        log_prob_key=(GROUP, "sample_log_prob"))
    critic_net = _mlp(dim, 1, n, cfg.hidden, centralised=cfg.centralised_critic).to(device)
    if cfg.init == "orthogonal":
        _orthogonal(actor_net, 0.01)
        _orthogonal(critic_net, 1.0)
    critic = TensorDictModule(critic_net, in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "state_value")])
    loss = ClipPPOLoss(actor_network=actor, critic_network=critic, clip_epsilon=cfg.clip_epsilon,
                       entropy_coeff=cfg.entropy_coef, normalize_advantage=cfg.normalize_advantage,
                       loss_critic_type=cfg.critic_loss, critic_coeff=cfg.critic_coef, reduction="none")
    loss.set_keys(reward=(GROUP, "reward"), action=(GROUP, "action"), sample_log_prob=(GROUP, "sample_log_prob"),
                  value=(GROUP, "state_value"), done=(GROUP, "done"), terminated=(GROUP, "terminated"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=cfg.gamma, lmbda=cfg.lmbda)
    return actor_net, actor, loss


def train(session: Session, seed: int, **options: Any) -> Snapshot:
    """Train MAPPO on ``session.env`` (a batched env without autoreset) until the budget is spent."""
    cfg = MAPPOTrainConfig.from_options(options)
    device = pick_device(cfg.device, "mappo.device")
    env = SwarmTorchRLEnv(venv=session.env, device=device)
    actor_net, actor, loss = _ppo_loss(env, cfg, device)
    optim = torch.optim.Adam(loss.parameters(), lr=cfg.lr)
    frames = cfg.steps_per_batch * env.batch_size.numel()
    buffer = ReplayBuffer(storage=LazyTensorStorage(frames, device=device), sampler=SamplerWithoutReplacement(),
                          batch_size=min(cfg.minibatch_size, frames))

    def snapshot(target_env: Any) -> MAPPOPolicy:
        # evaluated on the CPU, one robot-step at a time: a copy of the weights there
        return MAPPOPolicy(copy.deepcopy(actor_net).cpu().eval(), agent_names(target_env), seed=seed, env=target_env)

    with warnings.catch_warnings():  # TorchRL's notes on its own weight-sync API, raised on import
        warnings.simplefilter("ignore", DeprecationWarning)
        from torchrl.collectors import Collector

        collector = Collector(env, actor, frames_per_batch=frames, total_frames=-1)
    session.report(snapshot)
    log = logging.getLogger("torchrl")
    level = log.level
    log.setLevel(logging.WARNING)  # not a line per run on the study's terminal ("Initialized LazyTensorStorage")
    try:
        for batch in collector:
            with torch.no_grad():
                loss.value_estimator(batch, params=loss.critic_network_params,
                                     target_params=loss.target_critic_network_params)
            buffer.extend(batch.reshape(-1))
            for _ in range(cfg.epochs):
                for _ in range(max(1, frames // buffer.batch_size)):
                    sample = buffer.sample()
                    parts = loss(sample)
                    total = _masked_mean(parts["loss_objective"] + parts["loss_critic"] + parts["loss_entropy"],
                                         sample, cfg.mask_finished)
                    optim.zero_grad()
                    total.backward()
                    nn.utils.clip_grad_norm_(loss.parameters(), cfg.max_grad_norm)
                    optim.step()
            collector.update_policy_weights_()
            session.report(snapshot)
            if session.done:
                break
    finally:
        log.setLevel(level)
        collector.shutdown()
    return snapshot
