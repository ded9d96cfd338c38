"""The batched swarm env as a Stable-Baselines3 ``VecEnv``: one slot per robot, one shared network.

:class:`SwarmSB3VecEnv` exposes the ``num_envs x n_agents`` robots of a
:class:`swarmpqa.vector.SwarmVectorEnv` as ``num_envs * n_agents`` SB3 sub-envs (slot ``w * n_agents + i``
is robot ``i`` of world ``w``), so a single-agent algorithm trains one policy shared by every robot
(parameter sharing)::

    vec = SwarmSB3VecEnv(num_envs=16, n_agents=8, obstacle_density=0.1)
    model = PPO("MlpPolicy", vec, seed=0)         # 128 slots, no SuperSuit, no per-robot dicts
    model.learn(100_000)

Episodes are per robot: a slot is ``done`` on the step its robot's period ends, with the robot's last
observation in ``infos[k]["terminal_observation"]`` (and ``"TimeLimit.truncated"`` at the step limit), as
SB3 expects. Until its world resets, a finished robot's slot reads zeros and gets reward 0 (SuperSuit's
black death, without the ``done`` flag); worlds reset in the same step their last robot finishes. Seeds
(``seed(s)`` or ``reset`` after it) give world ``w`` the seed ``s + w``. ``venv=`` takes a batched env
built elsewhere instead of flat options (one with ``autoreset=True``, e.g. with a ``tasks`` source that
says what every reset draws). Needs the ``sb3`` extra.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from swarmpqa.vector import SwarmVectorEnv, vector_env


class SwarmSB3VecEnv(VecEnv):
    """``num_envs`` worlds x ``n_agents`` robots as one SB3 vector env of robot slots."""

    def __init__(self, num_envs: int = 1, n_agents: int = 8, venv: SwarmVectorEnv | None = None,
                 **env_options: Any) -> None:
        if venv is None:
            venv = vector_env(num_envs, n_agents=n_agents, autoreset=True, **env_options)
        elif env_options or not venv.autoreset:
            raise ValueError("venv= takes a batched env with autoreset=True and no further env options")
        self.venv: SwarmVectorEnv = venv
        self.num_worlds, self.n_agents = self.venv.num_envs, self.venv.n_agents
        super().__init__(self.num_worlds * self.n_agents, self.venv.single_observation_space,
                         self.venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        obs, _ = self.venv.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return obs.reshape(self.num_envs, -1)

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """World ``w`` gets ``seed + w`` at the next reset (slots of one world share their world's seed)."""
        self._seeds = [seed] + [None] * (self.num_envs - 1)
        if seed is None:
            return [None] * self.num_envs
        return [seed + k // self.n_agents for k in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_worlds, self.n_agents)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_async must be called before step_wait")
        actions, self._actions = self._actions.astype(np.int64), None
        obs, rew, term, trunc, infos = self.venv.step(actions)
        done = (term | trunc).reshape(-1)
        reset = infos["_final_obs"]
        obs = obs.reshape(self.num_envs, -1)
        slot_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for k in np.flatnonzero(done).tolist():
            w, i = divmod(k, self.n_agents)
            last = infos["final_obs"][w, i] if reset[w] else obs[k].copy()
            slot_infos[k] = {"terminal_observation": last,
                             "TimeLimit.truncated": bool(trunc[w, i] and not term[w, i])}
            if not reset[w]:
                obs[k] = 0.0  # its next "episode" starts as padding until the world resets
        return obs, rew.reshape(-1).astype(np.float32), done, slot_infos

    def close(self) -> None:
        self.venv.close()

    # the attribute protocol: every slot shares the one env object
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return [getattr(self.venv, method_name)(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices
