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

Every policy has one :class:`PolicyEntry` (its factory, and for a policy trained on the batched env its
trainer and the trainer's config), registered by :func:`register_policy`; the built-in ones are
registered by that same call at the end of this module. Third-party packages call it, or declare an
entry point in the ``swarmpqa.policies`` group (value: ``"module:factory"`` or ``"module:ENTRY"`` naming
a :class:`PolicyEntry`), which every process finds; a factory is called as ``factory(env, seed=...,
**options)``. This module imports no torch.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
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
Ref = Callable[..., Any] | str  # a callable, or "module:attr" imported when first needed


@dataclass(frozen=True)
class PolicyEntry:
    """Everything the project knows of one policy, registered in one place.

    ``factory(env, seed=..., **options) -> Policy`` builds it (and, with ``path=...``, loads a saved one).
    A policy that trains on the batched env also names its ``trainer`` (``trainer(session, seed,
    **options) -> Snapshot``, the protocol of :mod:`policies.training`) and its ``trainer_config``
    (``trainer_config(budget, num_envs, n_agents, **options)`` -> the trainer's config dataclass, recorded
    field by field in a study's ``config.json``). Each may be a callable or a lazy ``"module:attr"``
    string, so that a torch-based entry costs nothing until it is used. ``autoreset`` is what the trainer
    expects of the batched env it is handed (Gymnasium's same-step autoreset, or worlds it resets itself).
    """

    factory: Ref
    trainer: Ref | None = None
    trainer_config: Ref | None = None
    autoreset: bool = True

    def __post_init__(self) -> None:
        for name in ("factory", "trainer", "trainer_config"):
            ref = getattr(self, name)
            if name != "factory" and ref is None:
                continue
            if not (callable(ref) or (isinstance(ref, str) and ":" in ref)):
                raise ValueError(f"PolicyEntry.{name} must be a callable or a 'module:attr' string, got {ref!r}")
        if not isinstance(self.autoreset, bool):
            raise ValueError(f"PolicyEntry.autoreset must be a bool, got {self.autoreset!r}")
        if (self.trainer is None) != (self.trainer_config is None):
            raise ValueError("PolicyEntry.trainer and trainer_config come together: a trainer's config is "
                             "what a study records of it")


_REGISTRY: dict[str, PolicyEntry] = {}
_ENTRY_POINT_GROUP = "swarmpqa.policies"
_entry_points_loaded = False
_from_entry_points: set[str] = set()  # names whose entry point may name a PolicyEntry: resolved on first use


def register_policy(name: str, factory: Ref | PolicyEntry, *, trainer: Ref | None = None,
                    trainer_config: Ref | None = None, autoreset: bool = True, overwrite: bool = False) -> None:
    """Register a policy under ``name``: its ``factory`` (a callable or a lazy ``"module:attr"`` string),
    and for a policy with a trainer on the batched env its ``trainer`` and ``trainer_config`` (see
    :class:`PolicyEntry`; or pass a whole :class:`PolicyEntry` as ``factory``). The built-in policies are
    registered by this same call."""
    if not isinstance(name, str) or not name or ":" in name or "+" in name:
        raise ValueError(f"policy name must be a non-empty string without ':' or '+', got {name!r}")
    if name in _REGISTRY and not overwrite:
        raise ValueError(f"policy {name!r} is already registered")
    entry = factory if isinstance(factory, PolicyEntry) else PolicyEntry(factory, trainer, trainer_config, autoreset)
    if isinstance(factory, PolicyEntry) and (trainer is not None or trainer_config is not None):
        raise ValueError("register_policy: give a PolicyEntry or the trainer fields, not both")
    _REGISTRY[name] = entry
    _from_entry_points.discard(name)


def _registry() -> dict[str, PolicyEntry]:
    """The registry, with the ``swarmpqa.policies`` entry points of installed packages added once (an entry
    point names a factory or a :class:`PolicyEntry`; a name registered in code wins)."""
    global _entry_points_loaded
    if not _entry_points_loaded:
        _entry_points_loaded = True
        try:
            eps = metadata.entry_points(group=_ENTRY_POINT_GROUP)
        except Exception:  # pragma: no cover - broken metadata
            eps = ()
        for ep in eps:
            if ep.name not in _REGISTRY and ":" in ep.value:
                _REGISTRY[ep.name] = PolicyEntry(ep.value)
                _from_entry_points.add(ep.name)
    return _REGISTRY


def _load(ref: Ref, what: str) -> Any:
    if not isinstance(ref, str):
        return ref
    module, _, attr = ref.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except ImportError as err:
        raise ImportError(f"{what} needs an optional dependency: {err}. "
                          f"Install the matching extra, e.g. pip install -e '.[all]'") from err


def policy_entry(name: str) -> PolicyEntry:
    """The registered entry of ``name`` (``ValueError`` naming the registered ones otherwise). An entry point
    that names a :class:`PolicyEntry` object is resolved to it here (importing its module)."""
    registry = _registry()
    if name not in registry:
        raise ValueError(f"unknown policy {name!r}; registered: {sorted(registry)}")
    entry = registry[name]
    if name in _from_entry_points:
        target = _load(entry.factory, f"policy {name!r}")
        _from_entry_points.discard(name)
        entry = registry[name] = target if isinstance(target, PolicyEntry) else PolicyEntry(target)
    return entry


def registered_policies() -> list[str]:
    """Names that :func:`make_policy` accepts."""
    return sorted(_registry())


def trainable_policies() -> tuple[str, ...]:
    """Names of the registered policies with a trainer, in registration order (an entry point whose module
    cannot be imported here counts as without)."""
    out = []
    for name in list(_registry()):
        try:
            entry = policy_entry(name)
        except ImportError:
            continue
        if entry.trainer is not None:
            out.append(name)
    return tuple(out)


def _resolve(name: str) -> PolicyFactory:
    entry = policy_entry(name)
    return _load(entry.factory, f"policy {name!r}")


def trainer_of(name: str) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """``(trainer, trainer_config)`` of ``name`` (``ValueError`` for a policy without a trainer,
    ``ImportError`` naming the extra)."""
    entry = policy_entry(name)
    if entry.trainer is None:
        raise ValueError(f"policy {name!r} has no trainer; trainable: {', '.join(trainable_policies())}")
    return _load(entry.trainer, f"training {name!r}"), _load(entry.trainer_config, f"training {name!r}")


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


# the built-in policies, registered as a user's would be (lazily: the torch-based ones cost nothing until asked for)
for _name, _factory, _trainer, _autoreset in (
    ("layered_pqa", "swarmpqa.learning.agent:make_layered_pqa", None, True),
    ("layered_ra", "swarmpqa.learning.agent:make_layered_ra", None, True),
    ("layered", "swarmpqa.learning.agent:make_layered", None, True),
    ("prior", "swarmpqa.learning.agent:make_layered_prior", None, True),
    ("random", "policies.random:make", None, True),
    ("apf", "policies.apf:make", None, True),
    ("orca", "policies.orca:make", None, True),
    # trained on the batched env by their trainers (policies/training.py), loaded with path=...; TorchRL's
    # collector resets finished worlds itself
    ("mappo", "policies.torchrl_mappo:make", "policies.mappo_trainer", False),
    ("sb3_ppo", "policies.sb3:make", "policies.sb3_trainer", True),
    ("dqn", "policies.dqn:make", "policies.dqn_trainer", True),
):
    register_policy(_name, _factory, trainer=_trainer and f"{_trainer}:train",
                    trainer_config=_trainer and f"{_trainer}:config_for", autoreset=_autoreset)
