"""The batched swarm env (:class:`swarmpqa.vector.SwarmVectorEnv`) as a TorchRL ``EnvBase``.

:class:`SwarmTorchRLEnv` has batch size ``(num_envs,)`` and one agent group ``"agents"`` of ``n_agents``
robots, laid out as TorchRL's multi-agent envs (VMAS) do, so BenchMARL and TorchRL's multi-agent losses
take it as it is (:class:`policies.benchmarl_task.SwarmVectorTask`):

* ``("agents", "observation")`` ``(E, N, D)`` float32, ``("agents", "action")`` ``(E, N)`` categorical,
  ``("agents", "reward")`` ``(E, N, 1)``, ``("agents", "info")`` the numeric infos of
  :data:`policies.adapters.NUMERIC_INFO_KEYS` ``(E, N)`` each;
* ``("agents", "done" | "terminated" | "truncated")`` ``(E, N, 1)``: True from the step a robot's period
  ends until its world resets (a finished robot sees zeros and gets reward 0 meanwhile, as with
  SuperSuit's black death); the root ``done``/``terminated``/``truncated`` ``(E, 1)`` are True when no
  robot of the world is left (``truncated`` when some robot hit the step limit).

Resets follow TorchRL: the collector resets the worlds flagged in ``"_reset"`` (the inner env runs with
``autoreset=False``); ``set_seed(s)`` seeds world ``w`` with ``s + w`` at the next full reset. Arrays
move between numpy and torch once per step for the whole batch (no per-robot dicts). ``venv=`` takes a
batched env built elsewhere (``autoreset=False``; e.g. with a ``tasks`` source that says what every
reset draws) instead of flat options. Needs torchrl.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from policies.adapters import NUMERIC_INFO_KEYS
from swarmpqa.codes import OUTCOME_COLLISION as _COLLISION
from swarmpqa.codes import OUTCOME_GOAL as _GOAL
from swarmpqa.vector import SwarmVectorEnv, vector_env

GROUP = "agents"


class SwarmTorchRLEnv(EnvBase):
    """``num_envs`` swarm worlds as one TorchRL env (see the module docstring)."""

    batch_locked = True

    def __init__(self, num_envs: int = 1, seed: int | None = None, device: str | torch.device = "cpu",
                 venv: SwarmVectorEnv | None = None, **env_options: Any) -> None:
        if venv is None:
            venv = vector_env(num_envs, autoreset=False, **env_options)
        elif env_options or venv.autoreset:
            raise ValueError("venv= takes a batched env with autoreset=False and no further env options")
        self.venv: SwarmVectorEnv = venv
        super().__init__(device=device, batch_size=torch.Size([self.venv.num_envs]))
        E, N = self.venv.num_envs, self.venv.n_agents
        self.n_agents = N
        self.group_map = {GROUP: [f"robot_{i}" for i in range(N)]}
        space = self.venv.single_observation_space
        lo = torch.as_tensor(np.broadcast_to(space.low, (E, N) + space.shape).copy())
        hi = torch.as_tensor(np.broadcast_to(space.high, (E, N) + space.shape).copy())
        info = Composite({k: Unbounded(shape=(E, N), dtype=torch.float32, device=self.device)
                          for k in NUMERIC_INFO_KEYS},
                         shape=(E, N), device=self.device)
        self.observation_spec = Composite(
            {GROUP: Composite({"observation": Bounded(lo, hi, shape=(E, N) + space.shape, dtype=torch.float32,
                                                      device=self.device), "info": info},
                              shape=(E, N), device=self.device)}, shape=(E,), device=self.device)
        self.action_spec = Composite(
            {GROUP: Composite({"action": Categorical(self.venv.single_action_space.n, shape=(E, N),
                                                     dtype=torch.int64, device=self.device)},
                              shape=(E, N), device=self.device)}, shape=(E,), device=self.device)
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded(shape=(E, N, 1), dtype=torch.float32, device=self.device)},
                              shape=(E, N), device=self.device)}, shape=(E,), device=self.device)
        flag = Categorical(2, shape=(E, 1), dtype=torch.bool, device=self.device)
        agent_flag = Categorical(2, shape=(E, N, 1), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(
            {"done": flag.clone(), "terminated": flag.clone(), "truncated": flag.clone(),
             GROUP: Composite({"done": agent_flag.clone(), "terminated": agent_flag.clone(),
                               "truncated": agent_flag.clone()}, shape=(E, N), device=self.device)},
            shape=(E,), device=self.device)
        self._next_seed = seed
        self._term = np.zeros((E, N), bool)
        self._trunc = np.zeros((E, N), bool)

    # ------------------------------------------------------------------ EnvBase
    def _set_seed(self, seed: int | None) -> None:
        self._next_seed = seed

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        E = self.venv.num_envs
        mask = np.ones(E, bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(E).cpu().numpy().astype(bool)
        seed = None
        if self._next_seed is not None and mask.all():
            seed, self._next_seed = self._next_seed, None
        obs, infos = self.venv.reset_worlds(mask, seed=seed)
        self._term[mask], self._trunc[mask] = False, False
        return self._output(obs, None, infos)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get((GROUP, "action")).reshape(self.venv.num_envs, self.n_agents)
        obs, rew, term, trunc, infos = self.venv.step(actions.cpu().numpy().astype(np.int64))
        self._term |= term
        self._trunc |= trunc
        return self._output(obs, rew, infos)

    def _output(self, obs: np.ndarray, rew: np.ndarray | None, infos: dict[str, np.ndarray]) -> TensorDictBase:
        E, N = self.venv.num_envs, self.n_agents
        dev = self.device
        agent_done = self._term | self._trunc  # (E, N): period over, until the world resets
        world_done = agent_done.all(axis=1, keepdims=True)
        world_trunc = world_done & self._trunc.any(axis=1, keepdims=True)
        terms = infos["reward_terms"]
        numeric = {name: terms[..., k] for k, name in enumerate(self.venv.reward_names) if name in NUMERIC_INFO_KEYS}
        numeric["success"] = infos["outcome"] == _GOAL
        numeric["collision"] = infos["outcome"] == _COLLISION
        info = TensorDict({k: torch.as_tensor(numeric[k], dtype=torch.float32) for k in NUMERIC_INFO_KEYS},
                          batch_size=(E, N))

        def flag(a: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(a.copy())

        agents = TensorDict({
            "observation": torch.from_numpy(obs), "info": info,
            "done": flag(agent_done[..., None]), "terminated": flag(self._term[..., None]),
            "truncated": flag(self._trunc[..., None]),
        }, batch_size=(E, N))
        if rew is not None:  # a step's output (a reset has none)
            agents.set("reward", torch.as_tensor(rew, dtype=torch.float32).unsqueeze(-1))
        return TensorDict({GROUP: agents, "done": flag(world_done), "terminated": flag(world_done & ~world_trunc),
                           "truncated": flag(world_trunc)}, batch_size=(E,), device=dev)


def torchrl_vector_env(num_envs: int = 1, seed: int | None = None, device: str | torch.device = "cpu",
                       **env_options: Any) -> SwarmTorchRLEnv:
    """:class:`SwarmTorchRLEnv` from flat env options (``n_agents=8, obstacle_density=0.1``)."""
    return SwarmTorchRLEnv(num_envs, seed=seed, device=device, **env_options)
