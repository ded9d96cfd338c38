"""The swarm env as a BenchMARL task, so any BenchMARL algorithm (MAPPO, IPPO, QMIX, ...) can train on it.

BenchMARL describes an environment by a :class:`benchmarl.environments.common.TaskClass`;
:class:`SwarmTask` builds the TorchRL env of :func:`policies.torchrl_mappo.torchrl_env` from flat env
options (``SwarmTask.from_options(n_agents=4, obstacle_density=0.1, max_steps=200)``). All robots form
the one group ``"agents"``; actions are discrete; there is no global state and no action mask.

:class:`SwarmVectorTask` is the same task on the batched env (:class:`policies.torchrl_vector.SwarmTorchRLEnv`):
BenchMARL's ``n_envs_per_worker`` worlds become the env's batch, stepped in one process without per-robot
dicts, instead of a ``SerialEnv`` of padded PettingZoo envs.

BenchMARL 1.5 lists ``torchvision`` as a hard requirement but nothing on this path imports it (it is
installed here with ``--no-deps``); its ``Experiment`` seeds the global ``random``/``numpy``/``torch``
RNGs itself (``benchmarl.utils.seed_everything``), which is BenchMARL's choice, not ours.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

from benchmarl.environments.common import TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

from policies.torchrl_mappo import torchrl_env
from policies.torchrl_vector import torchrl_vector_env
from swarmpqa.config import config_from_kwargs


class SwarmTask(TaskClass):
    """BenchMARL task over the swarm env; ``config`` holds flat :func:`swarmpqa.parallel_env` options."""

    @classmethod
    def from_options(cls, **env_options: Any) -> SwarmTask:
        config_from_kwargs(**env_options)  # validate now: a bad option raises ValueError naming it
        return cls("SWARM", dict(env_options))

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        options = copy.deepcopy(self.config)
        return lambda: torchrl_env(seed=seed, device=device, **options)

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        # SuperSuit's black death ends an episode one (empty) step after the last robot finished
        return config_from_kwargs(**self.config).max_steps + 1

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def _only(self, env: EnvBase, key: str) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()  # BenchMARL builds models per agent group
        for group in self.group_map(env):
            for k in list(spec[group].keys()):
                if k != key:
                    del spec[group][k]
        return spec

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._only(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return self._only(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    @staticmethod
    def env_name() -> str:
        return "swarmpqa"


class SwarmVectorTask(SwarmTask):
    """:class:`SwarmTask` on the batched env: ``num_envs`` worlds in one TorchRL env of batch size ``(num_envs,)``."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        options = copy.deepcopy(self.config)
        return lambda: torchrl_vector_env(num_envs, seed=seed, device=device, **options)

    def max_steps(self, env: EnvBase) -> int:
        return config_from_kwargs(**self.config).max_steps

    @staticmethod
    def env_name() -> str:
        return "swarmpqa_vector"
