"""TorchRL side of the swarm: the env as a TorchRL ``PettingZooWrapper`` and a MAPPO actor as a Policy.

* :func:`torchrl_env` wraps a padded swarm env (:func:`policies.adapters.padded`: fixed agent set,
  float infos) in TorchRL's ``PettingZooWrapper`` with all robots in one group ``"agents"``, so a
  parameter-shared actor sees ``("agents", "observation")`` of shape ``(n_agents, obs_dim)``.
* :class:`MAPPOPolicy` drives the swarm with a TorchRL ``MultiAgentMLP`` actor (the network BenchMARL's
  MLP model builds), e.g. one trained by BenchMARL's MAPPO (:meth:`MAPPOPolicy.from_benchmarl`, see
  ``examples/benchmarl_mappo.py``). Finished robots are fed zeros, as in training (a shared,
  decentralised actor, the default, sees one robot at a time, so they do not matter). Evaluation takes
  the most likely action; training mode draws from the softmax with the policy's own generator.
  ``learn`` is a no-op: train with BenchMARL/TorchRL (:mod:`policies.mappo_trainer` trains one on the
  batched env) and wrap the result. Needs the ``benchmarl`` extra (torch, torchrl).

Checkpoints are weights only: :meth:`MAPPOPolicy.save` writes the actor's tensors and the JSON that
rebuilds it (sizes, depth, activation by name) as one :mod:`swarmpqa.checkpoint` file (``mappo.*.ckpt``:
one checksum, atomic switch, nothing pickled), and :func:`load_actor` checks every tensor against the
rebuilt actor before using it.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.modules import MultiAgentMLP

from policies.adapters import padded
from policies.common import agent_names, check_seed, layer_widths, live_only
from policies.qnet import pick_device
from policies.torch_state import module_arrays, module_state, only_known
from swarmpqa import parallel_env
from swarmpqa.checkpoint import read_checkpoint, write_checkpoint
from swarmpqa.policy import PolicyBase

GROUP = "agents"
CHECKPOINT, FORMAT = "mappo", "policies.torchrl_mappo/2"


def torchrl_env(seed: int | None = None, device: str | torch.device = "cpu", **env_options: Any
                ) -> PettingZooWrapper:
    """A padded swarm env (flat ``env_options`` of :func:`swarmpqa.parallel_env`) as a TorchRL env."""
    if isinstance(device, str):
        pick_device(device, "torchrl.device")
    env = padded(parallel_env(**env_options))
    with warnings.catch_warnings():  # "tested with pettingzoo 1.24.3": this env is tested here instead
        warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
        return PettingZooWrapper(env, categorical_actions=True, use_mask=False, seed=seed, device=device,
                                 group_map={GROUP: list(env.possible_agents)})


def _activation_name(cls: type) -> str:
    name = cls.__name__
    if getattr(nn, name, None) is not cls:
        raise ValueError(f"activation {cls!r} is not a torch.nn class, it cannot be saved by name")
    return name


class MAPPOPolicy(PolicyBase):
    """A ``MultiAgentMLP`` actor (observations -> action logits per robot) as a swarm Policy."""

    def __init__(self, actor: MultiAgentMLP, agents: Sequence[str], seed: int | None = None,
                 env: Any = None) -> None:
        if not isinstance(actor, MultiAgentMLP):
            raise ValueError(f"actor must be a torchrl MultiAgentMLP, got {type(actor).__name__}")
        if actor.n_agents != len(agents):
            raise ValueError(f"actor is for {actor.n_agents} agents, the env has {len(agents)}")
        self.agents, self.env = list(agents), env
        self._index = {a: i for i, a in enumerate(self.agents)}
        self._set_actor(actor)
        self.seed(seed)

    def _set_actor(self, actor: MultiAgentMLP) -> None:
        self.actor = actor.eval()
        # a shared, decentralised actor is one MLP applied to each robot: run that plain MLP on the robots
        # present (what MultiAgentMLP computes, without its per-call parameter plumbing)
        self._per_robot = actor.get_stateful_net().eval() if actor.share_params and not actor.centralized else None

    @classmethod
    def from_benchmarl(cls, experiment: Any, env: Any, seed: int | None = None) -> MAPPOPolicy:
        """Take the trained actor network out of a BenchMARL ``Experiment`` (group ``"agents"``)."""
        nets = [m for m in experiment.policy.modules() if isinstance(m, MultiAgentMLP)]
        if len(nets) != 1:
            raise ValueError(f"expected one MultiAgentMLP in the experiment's policy, found {len(nets)}")
        src = nets[0]
        actor = _build(src.n_agent_inputs, src.n_agent_outputs, src.n_agents, src.num_cells, src.depth,
                       src.activation_class, src.share_params, src.centralized)
        actor.load_state_dict(src.state_dict())
        return cls(actor.to("cpu"), agent_names(env), seed=seed, env=env)

    def seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(check_seed(seed))

    def logits(self, observations: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Action logits per agent in ``observations``; absent robots are fed zeros."""
        for a in observations:
            if a not in self._index:
                raise ValueError(f"MAPPO policy was built for {self.agents}; unknown agent {a!r}")
        if not observations:
            return {}
        param = next(self.actor.parameters())
        if self._per_robot is not None:
            rows = np.stack([np.asarray(o, np.float32) for o in observations.values()])  # (n_live, D)
            with torch.no_grad():
                out = self._per_robot(torch.as_tensor(rows, device=param.device)).cpu().numpy()
            return {a: out[k].astype(np.float64) for k, a in enumerate(observations)}
        full = np.zeros((len(self.agents), self.actor.n_agent_inputs), np.float32)  # (n_agents, D)
        for a, o in observations.items():
            full[self._index[a]] = o
        with torch.no_grad():
            out = self.actor(torch.as_tensor(full, device=param.device)[None])[0].cpu().numpy()
        return {a: out[self._index[a]].astype(np.float64) for a in observations}

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> dict[str, int]:
        logits = self.logits(live_only(self.env, observations))
        if not self.training:
            return {a: int(np.argmax(z)) for a, z in logits.items()}
        out = {}
        for a, z in logits.items():
            p = np.exp(z - z.max())
            out[a] = int(self._rng.choice(len(p), p=p / p.sum()))
        return out

    def _meta(self) -> dict[str, Any]:
        a = self.actor
        cells = a.num_cells if isinstance(a.num_cells, int) or a.num_cells is None else list(a.num_cells)
        return {"policy": "mappo", "agents": self.agents, "n_agent_inputs": a.n_agent_inputs,
                "n_agent_outputs": a.n_agent_outputs, "num_cells": cells, "depth": a.depth,
                "activation": _activation_name(a.activation_class), "share_params": a.share_params,
                "centralized": a.centralized}

    def save(self, path: str | Path) -> None:
        """Weights only: one transactional checkpoint under folder ``path`` (see the module docstring)."""
        write_checkpoint(path, CHECKPOINT, FORMAT, self._meta(), module_arrays("actor", self.actor))

    def load(self, path: str | Path) -> None:
        self._set_actor(load_actor(path, self.agents))


def _build(inputs: int, outputs: int, n_agents: int, num_cells: Any, depth: Any, activation: type,
           share_params: bool, centralized: bool) -> MultiAgentMLP:
    return MultiAgentMLP(n_agent_inputs=inputs, n_agent_outputs=outputs, n_agents=n_agents,
                         centralized=centralized, share_params=share_params, num_cells=num_cells,
                         depth=depth, activation_class=activation)


def load_actor(path: str | Path, agents: Sequence[str]) -> MultiAgentMLP:
    """The actor written by :meth:`MAPPOPolicy.save`; a corrupt or mismatched folder raises ValueError."""
    where = f"MAPPO checkpoint under {str(path)!r}"
    try:
        meta, arrays = read_checkpoint(path, CHECKPOINT, FORMAT)
    except ValueError as err:
        raise ValueError(f"cannot read a MAPPO actor from {str(path)!r}: {err}") from err
    if meta.get("policy") != "mappo":
        raise ValueError(f"{where} is not a MAPPO checkpoint: {meta.get('policy')!r}")
    if meta.get("agents") != list(agents):
        raise ValueError(f"{where} was saved for agents {meta.get('agents')}, this env has {list(agents)}")
    activation = getattr(nn, str(meta.get("activation")), None)
    if not (isinstance(activation, type) and issubclass(activation, nn.Module)):
        raise ValueError(f"{where} names an unknown activation {meta.get('activation')!r}")
    try:
        with torch.random.fork_rng(devices=[]):  # the weights are overwritten below
            actor = _build(meta["n_agent_inputs"], meta["n_agent_outputs"], len(agents), meta["num_cells"],
                           meta["depth"], activation, meta["share_params"], meta["centralized"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{where} cannot rebuild the actor: {err!r}") from err
    only_known(where, arrays, ("actor",))
    actor.load_state_dict(module_state(where, "actor", arrays, actor))
    return actor


def make(env: Any, seed: int | None = None, path: str | Path | None = None,
         hidden: Sequence[int] = (256, 256)) -> MAPPOPolicy:
    """A :class:`MAPPOPolicy` for ``env``: loaded from ``path``, or untrained with ``hidden`` layers.

    A fresh actor (parameter-shared, decentralised, Tanh, like BenchMARL's default MLP) draws its
    weights under ``seed`` without touching the global torch RNG.
    """
    agents = agent_names(env)
    if path is not None:
        return MAPPOPolicy(load_actor(path, agents), agents, seed=seed, env=env)
    hidden = layer_widths(hidden, "mappo.hidden")
    space = env.observation_space(agents[0])
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0 if seed is None else check_seed(seed))
        actor = _build(int(space.shape[0]), int(env.action_space(agents[0]).n), len(agents),
                       [int(h) for h in hidden], None, nn.Tanh, True, False)
    return MAPPOPolicy(actor, agents, seed=seed, env=env)
