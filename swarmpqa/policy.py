"""One interface for anything that drives the whole swarm, and a registry of them by name.

A :class:`Policy` acts for every live agent of a parallel env at once and may learn from each parallel
step. The layered Q-learner, the classical baselines (random, APF, ORCA) and the torch DQN all implement
it, so any experiment can swap one for another with ``--policy NAME``::

    policy = make_policy("random", env, seed=0)
    obs, infos = env.reset(seed=0)
    policy.reset(obs, infos)
    while env.agents:
        actions = policy.act(obs, infos)
        nxt, rew, term, trunc, infos = env.step(actions)
        policy.learn(obs, actions, rew, nxt, term, trunc, infos)
        obs = nxt

Third-party packages register a policy with :func:`register_policy` or through the
``swarmpqa.policies`` entry-point group (value: ``"module:factory"``); a factory is called as
``factory(env, seed=..., **options)``. This module imports no torch.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

Obs = Mapping[str, Any]
Actions = dict[str, int]


@runtime_checkable
class Policy(Protocol):
    """The swarm policy protocol: act, learn, reset, seed, save, load."""

    def act(self, observations: Obs, infos: Mapping[str, dict] | None = None) -> Actions:
        """Return one action per agent in ``observations`` (only those agents)."""

    def learn(self, observations: Obs, actions: Mapping[str, int], rewards: Mapping[str, float],
              next_observations: Obs, terminations: Mapping[str, bool], truncations: Mapping[str, bool],
              infos: Mapping[str, dict]) -> None:
        """Learn from one parallel step; a no-op for fixed policies."""

    def reset(self, observations: Obs, infos: Mapping[str, dict] | None = None) -> None:
        """Called after every ``env.reset``; clears per-episode state, keeps what was learned."""

    def seed(self, seed: int | None) -> None:
        """Reseed the policy's own ``numpy.random.Generator``."""

    def train(self, mode: bool = True) -> None:
        """Switch between training (explore, learn) and evaluation (greedy, frozen) behaviour."""

    def save(self, path: str | Path) -> None:
        """Write what was learned (and the config that made it) under ``path``."""

    def load(self, path: str | Path) -> None:
        """Read what :meth:`save` wrote; a corrupt or mismatched file raises ``ValueError``."""


class PolicyBase:
    """Convenience base with no-op ``learn``/``reset``/``save``/``load`` for fixed policies."""

    training: bool = True

    def train(self, mode: bool = True) -> None:
        self.training = bool(mode)

    def learn(self, observations, actions, rewards, next_observations, terminations, truncations,
              infos) -> None:  # noqa: D401 - protocol method
        return None

    def reset(self, observations, infos=None) -> None:
        return None

    def save(self, path) -> None:
        Path(path).mkdir(parents=True, exist_ok=True)

    def load(self, path) -> None:
        if not Path(path).exists():
            raise ValueError(f"policy checkpoint {str(path)!r} does not exist")


PolicyFactory = Callable[..., Policy]
# built-in policies, imported lazily so that the torch-based ones cost nothing until asked for
_REGISTRY: dict[str, PolicyFactory | str] = {
    "layered_pqa": "swarmpqa.learning.agent:make_layered_pqa",
    "layered_ra": "swarmpqa.learning.agent:make_layered_ra",
    "layered": "swarmpqa.learning.agent:make_layered",
    "prior": "swarmpqa.learning.agent:make_layered_prior",
    "random": "policies.random:make",
    "apf": "policies.apf:make",
    "orca": "policies.orca:make",
    "dqn": "policies.dqn:make",
    # trained by the trainers of policies/training.py (or the examples experiments/sb3_ppo.py,
    # experiments/benchmarl_mappo.py), loaded with path=...
    "sb3_ppo": "policies.sb3:make",
    "mappo": "policies.torchrl_mappo:make",
}
_ENTRY_POINT_GROUP = "swarmpqa.policies"


def register_policy(name: str, factory: PolicyFactory | str, *, overwrite: bool = False) -> None:
    """Register ``factory`` (a callable or a lazy ``"module:attr"`` string) under ``name``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"policy name must be a non-empty string, got {name!r}")
    if name in _REGISTRY and not overwrite:
        raise ValueError(f"policy {name!r} is already registered")
    _REGISTRY[name] = factory


def _load_entry_points() -> None:
    try:
        eps = metadata.entry_points(group=_ENTRY_POINT_GROUP)
    except Exception:  # pragma: no cover - broken metadata
        return
    for ep in eps:
        _REGISTRY.setdefault(ep.name, ep.value)


def registered_policies() -> list[str]:
    """Names that :func:`make_policy` accepts."""
    _load_entry_points()
    return sorted(_REGISTRY)


def _resolve(name: str) -> PolicyFactory:
    _load_entry_points()
    if name not in _REGISTRY:
        raise ValueError(f"unknown policy {name!r}; registered: {sorted(_REGISTRY)}")
    factory = _REGISTRY[name]
    if isinstance(factory, str):
        module, _, attr = factory.partition(":")
        try:
            factory = getattr(importlib.import_module(module), attr)
        except ImportError as err:
            raise ImportError(f"policy {name!r} needs an optional dependency: {err}. "
                              f"Install the matching extra, e.g. pip install -e '.[all]'") from err
        _REGISTRY[name] = factory
    return factory


def make_policy(name: str, env: Any, seed: int | None = None, mask: str | None = None, **options: Any) -> Policy:
    """Build the registered policy ``name`` for ``env``; with ``mask`` (``"shield"``) it flies behind that
    action mask (:class:`swarmpqa.masks.Masked`; not for the layered learner, which has its own shield)."""
    if mask is not None:
        from swarmpqa.masks import MASKS

        if mask not in MASKS:
            raise ValueError(f"mask must be one of {MASKS} or None, got {mask!r}")
    policy = _resolve(name)(env, seed=seed, **options)
    if mask is None:
        return policy
    from swarmpqa.masks import Masked

    return Masked(policy, env, mask)
