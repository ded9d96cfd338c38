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

Checkpoints are weights only: :meth:`SB3Policy.save` writes the network's tensors and a JSON of what
rebuilds it (spaces, ``net_arch``, activation and optimiser by name from allow-lists) as one
:mod:`swarmpqa.checkpoint` file, and loading it executes nothing. SB3's own ``.zip`` files are
pickles: :func:`load_sb3_policy` opens them only with ``trusted=True``, with a warning.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import supersuit as ss
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper
from torch import nn

from policies.adapters import padded
from policies.common import check_seed, layer_widths, live_only, stack
from policies.qnet import pick_device
from policies.torch_state import module_arrays, module_state, only_known
from swarmpqa import validation as check
from swarmpqa.checkpoint import read_checkpoint, write_checkpoint
from swarmpqa.policy import PolicyBase

CHECKPOINT, FORMAT = "sb3_policy", "policies.sb3/1"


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
    ``learn`` is a no-op: train with SB3 (``examples/sb3_ppo.py``) and wrap the result.
    """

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
        """Weights only: one transactional checkpoint under folder ``path`` (no pickle; see the module doc)."""
        save_sb3_policy(self.policy, path)

    def load(self, path: str | Path, trusted: bool = False) -> None:
        """Load a folder written by :meth:`save` (or, with ``trusted=True`` only, an SB3 ``.zip``)."""
        policy = load_sb3_policy(path, device=self.policy.device, trusted=trusted)
        policy.set_training_mode(False)
        self.policy = policy


# what rebuilds an ActorCriticPolicy: these constructor arguments, by name, from allow-lists
_ACTIVATIONS = {c.__name__: c for c in (nn.Tanh, nn.ReLU, nn.ELU, nn.LeakyReLU, nn.GELU, nn.SiLU, nn.Sigmoid)}
_OPTIMIZERS = {c.__name__: c for c in (torch.optim.Adam, torch.optim.AdamW, torch.optim.RMSprop, torch.optim.SGD)}
_PLAIN = ("normalize_images", "net_arch", "use_sde", "log_std_init", "squash_output", "full_std", "use_expln",
          "ortho_init", "optimizer_kwargs", "features_extractor_kwargs")


def _rebuild_spec(policy: ActorCriticPolicy) -> dict[str, Any]:
    """The JSON that rebuilds ``policy``'s architecture (``ValueError`` for what it cannot name)."""
    params = policy._get_constructor_parameters()
    obs, act = params["observation_space"], params["action_space"]
    if not isinstance(obs, spaces.Box) or not isinstance(act, spaces.Discrete):
        raise ValueError(f"weights-only SB3 checkpoints support Box observations and Discrete actions, got "
                         f"{type(obs).__name__} / {type(act).__name__}")
    names = {"activation_fn": (_ACTIVATIONS, params["activation_fn"]),
             "optimizer_class": (_OPTIMIZERS, params["optimizer_class"]),
             "features_extractor_class": ({FlattenExtractor.__name__: FlattenExtractor},
                                          params["features_extractor_class"])}
    spec: dict[str, Any] = {}
    for key, (allowed, cls) in names.items():
        if allowed.get(getattr(cls, "__name__", None)) is not cls:
            raise ValueError(f"weights-only SB3 checkpoints support {key} in {sorted(allowed)}, got {cls!r}")
        spec[key] = cls.__name__
    try:
        spec |= json.loads(json.dumps({k: params[k] for k in _PLAIN}, allow_nan=False))
    except (TypeError, ValueError) as err:
        raise ValueError(f"SB3 policy arguments are not plain JSON, cannot save them weights-only: {err}") from err
    spec["observation_space"] = {"shape": list(obs.shape), "dtype": str(obs.dtype)}
    spec["action_space"] = {"n": int(act.n), "start": int(act.start)}
    return spec


def quiet_logger() -> Logger:
    """An SB3 logger that writes nothing and makes no folder. Give it to a model (``model.set_logger``)
    before ``learn``: without one, every ``learn`` call configures SB3's default logger, which creates an
    empty ``SB3-<date>`` folder in the temp dir even when it logs nothing (one per update of a trainer
    that learns one rollout a call)."""
    return Logger(folder=None, output_formats=[])


def clone_policy(policy: ActorCriticPolicy) -> ActorCriticPolicy:
    """A new policy with ``policy``'s architecture and a copy of its weights (``copy.deepcopy`` fails on a
    policy mid-training); building it leaves the global torch generator where it was."""
    with torch.random.fork_rng(devices=[]):
        clone = type(policy)(**policy._get_constructor_parameters())
    clone.load_state_dict(policy.state_dict())
    return clone.to(policy.device)


def save_sb3_policy(policy: ActorCriticPolicy, path: str | Path) -> None:
    """Write ``policy`` as weights plus the JSON that rebuilds it (:mod:`swarmpqa.checkpoint`)."""
    spec = _rebuild_spec(policy)
    arrays = module_arrays("policy", policy)
    obs = policy.observation_space
    arrays |= {"observation_space.low": np.asarray(obs.low), "observation_space.high": np.asarray(obs.high)}
    write_checkpoint(path, CHECKPOINT, FORMAT, {"policy": "sb3_ppo", "rebuild": spec}, arrays)


def _from_checkpoint(path: Path, device: str | torch.device) -> ActorCriticPolicy:
    where = f"SB3 checkpoint under {str(path)!r}"
    meta, arrays = read_checkpoint(path, CHECKPOINT, FORMAT)
    spec = meta.get("rebuild")
    try:
        shape, dtype = tuple(spec["observation_space"]["shape"]), np.dtype(spec["observation_space"]["dtype"])
        low, high = arrays.pop("observation_space.low"), arrays.pop("observation_space.high")
        if low.shape != shape or high.shape != shape or not (np.all(low <= high)):
            raise ValueError("observation bounds do not fit the shape")
        obs = spaces.Box(low.astype(dtype), high.astype(dtype), dtype=dtype)
        act = spaces.Discrete(check.integer(spec["action_space"]["n"], "n", lo=1, hi=10**6),
                              start=check.integer(spec["action_space"]["start"], "start"))
        kwargs = {k: spec[k] for k in _PLAIN}
        kwargs["activation_fn"] = _ACTIVATIONS[spec["activation_fn"]]
        kwargs["optimizer_class"] = _OPTIMIZERS[spec["optimizer_class"]]
        if spec["features_extractor_class"] != FlattenExtractor.__name__:
            raise ValueError(f"unknown features extractor {spec['features_extractor_class']!r}")
        kwargs["features_extractor_class"] = FlattenExtractor
        with torch.random.fork_rng(devices=[]):  # the weights are overwritten below; leave the global RNG alone
            policy = ActorCriticPolicy(obs, act, lambda _: 0.0, **kwargs)
    except (KeyError, TypeError, ValueError, AssertionError) as err:
        raise ValueError(f"{where} cannot rebuild the policy: {err!r}") from err
    only_known(where, arrays, ("policy",))
    policy.load_state_dict(module_state(where, "policy", arrays, policy))
    return policy.to(device)


def load_sb3_policy(path: str | Path, device: str | torch.device = "cpu", trusted: bool = False
                    ) -> ActorCriticPolicy:
    """An SB3 policy from a folder written by :meth:`SB3Policy.save` (weights only: nothing is executed).

    SB3's own ``.zip`` files (``model.save``) are pickles, and unpickling runs whatever code the file
    holds: they are loaded only with ``trusted=True`` (and a warning), for files you made yourself.
    """
    p = Path(path)
    if p.is_dir() or not p.exists():
        return _from_checkpoint(p, device)
    if not check.boolean(trusted, "trusted"):
        raise ValueError(f"{str(p)!r} is an SB3 .zip, a pickle that runs code when loaded: pass trusted=True "
                         "only for a file you made yourself, or save the policy with SB3Policy.save (weights only)")
    warnings.warn(f"unpickling the SB3 file {str(p)!r} (trusted=True): it can run arbitrary code", stacklevel=2)
    try:
        return PPO.load(str(p), device=device).policy
    except Exception as err:  # truncated or foreign files all mean the same to the caller
        raise ValueError(f"cannot read an SB3 policy from {str(p)!r}: {err}") from err


def make(env: Any, seed: int | None = None, path: str | Path | None = None, device: str = "cpu",
         trusted: bool = False, **policy_kwargs: Any) -> SB3Policy:
    """An :class:`SB3Policy` for ``env``: loaded from ``path`` or, without it, untrained (fresh weights).

    ``path`` is a folder written by :meth:`SB3Policy.save`; an SB3 ``.zip`` needs ``trusted=True`` (see
    :func:`load_sb3_policy`). ``policy_kwargs`` go to SB3's ``ActorCriticPolicy`` (e.g.
    ``net_arch=[64, 64]``) for a fresh one; its initial weights are drawn under ``seed`` without
    touching the global torch RNG.
    """
    if isinstance(device, str):
        pick_device(device, "sb3.device")
    if path is not None:
        if policy_kwargs:
            raise ValueError(f"options {sorted(policy_kwargs)} apply only to a fresh policy, not with path")
        return SB3Policy(load_sb3_policy(path, device=device, trusted=trusted), seed=seed, env=env)
    arch = policy_kwargs.get("net_arch")
    if isinstance(arch, Mapping):  # separate actor and critic widths, e.g. {"pi": [64], "vf": [64]}
        for key, widths in arch.items():
            layer_widths(widths, f"sb3.net_arch[{key!r}]")
    elif arch is not None:
        layer_widths(arch, "sb3.net_arch")
    agent = env.possible_agents[0]
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0 if seed is None else check_seed(seed))
        policy = ActorCriticPolicy(env.observation_space(agent), env.action_space(agent),
                                   lambda _: 3e-4, **policy_kwargs).to(device)
    return SB3Policy(policy, seed=seed, env=env)
