"""Action masks any policy can fly behind: the layered learner's shield, without the learner.

The layered learner removes unsafe actions before it chooses (its ``shield`` option), so a comparison of
it against a policy that flies bare measures the shield as much as the learning. :class:`ShieldMask` is
the same one-step safety filter (:class:`swarmpqa.learning.shield.Shield`: every action whose move would
bring the robot within ``d_min`` of a sensed wall, obstacle or observed neighbour is unsafe) as a mask over
a policy's actions, and :class:`Masked` flies any :class:`~swarmpqa.policy.Policy` behind it::

    policy = make_policy("apf", env, seed=0, mask="shield")   # or Masked(make_policy("apf", env), env)

An action the mask allows passes unchanged. A forbidden one is replaced by the allowed action the policy
itself ranks highest, where it exposes its scores (``q_values`` of DQN, ``logits`` of MAPPO,
``probabilities`` of SB3 PPO), else by the allowed action whose turn is nearest the one it chose (ties: the
smaller turn). Where no action is safe the mask gives way (every action allowed), as the learner's does.
Replacement is deterministic, so a masked policy is exactly as reproducible as the policy it wraps. It
is a *deployment* shield: it changes what the robots do, not what a policy's own trainer sees (the
trainers of :mod:`policies.training` train unmasked); an off-policy learner driven through
:meth:`Masked.learn` learns from the actions actually taken.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from swarmpqa.config import SwarmConfig
from swarmpqa.learning.features import SensorGeometry
from swarmpqa.learning.shield import Shield

MASKS = ("shield",)
_SCORES = ("q_values", "logits", "probabilities")  # higher is better in each


class ShieldMask:
    """``(n, A)`` allowed actions of stacked observations of an env with ``config`` (module docstring)."""

    name = "shield"

    def __init__(self, config: SwarmConfig, margin: float | None = None) -> None:
        self.shield = Shield(SensorGeometry.from_config(config), margin)
        turns = np.asarray(config.robot.turn_angles, dtype=float)
        self.turn_angles = turns
        wrapped = (turns[None, :] - turns[:, None] + np.pi) % (2 * np.pi) - np.pi  # (chosen, other)
        # replacement order of each chosen action: nearest turn first, then the smaller turn
        self._nearest = np.lexsort((np.abs(turns)[None, :].repeat(len(turns), 0), np.abs(wrapped)), axis=1)

    def allowed(self, x: np.ndarray) -> np.ndarray:
        """``(n, A)`` bool: the safe actions of every row, or all of them where none is."""
        x = np.asarray(x, dtype=float)
        if x.ndim != 2:
            raise ValueError(f"observations must be stacked rows (n, D), got shape {x.shape}")
        if not np.isfinite(x).all():
            bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
            raise ValueError(f"observation rows {bad.tolist()} contain NaN or inf")
        safe = self.shield.safe(x)
        safe[~safe.any(axis=1)] = True
        return safe

    def nearest_allowed(self, chosen: np.ndarray, allowed: np.ndarray) -> np.ndarray:
        """Per row, ``chosen`` if allowed, else the allowed action whose turn is nearest to it."""
        chosen = np.asarray(chosen, np.int64)
        order = self._nearest[chosen]  # (n, A): candidate actions, best first
        ok = np.take_along_axis(allowed, order, axis=1)
        return order[np.arange(len(chosen)), ok.argmax(axis=1)]


def make_mask(name: str, config: SwarmConfig) -> ShieldMask:
    """The mask called ``name`` (one of :data:`MASKS`) for envs of ``config``."""
    if name != "shield":
        raise ValueError(f"mask must be one of {MASKS}, got {name!r}")
    return ShieldMask(config)


class Masked:
    """``policy`` flying behind ``mask`` (see the module docstring); every other call goes to ``policy``.

    ``interventions`` and ``decisions`` count the actions replaced and the actions taken since creation
    (the shield's share of the robots' choices).
    """

    def __init__(self, policy: Any, env: Any, mask: str | ShieldMask = "shield") -> None:
        if isinstance(policy, Masked):
            raise ValueError("this policy already flies behind a mask")
        if _is_layered(policy):
            raise ValueError("the layered learner has its own shield (LayeredQConfig.shield, --learner "
                             "shield=true|false); a mask applies to other policies")
        self.policy = policy
        self.mask = make_mask(mask, env.config) if isinstance(mask, str) else mask
        self.agent_index = dict(env.agent_index)
        self.interventions = 0
        self.decisions = 0

    # ------------------------------------------------------------------ acting
    def act(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> dict[str, int]:
        actions = self.policy.act(observations, infos)
        agents = [a for a in observations if a in actions]
        if not agents:
            return actions
        x = np.stack([np.asarray(observations[a], dtype=float) for a in agents])
        allowed = self.mask.allowed(x)
        chosen = np.array([int(actions[a]) for a in agents], np.int64)
        bad = np.flatnonzero(~allowed[np.arange(len(agents)), chosen])
        self.decisions += len(agents)
        if not len(bad):
            return actions
        self.interventions += len(bad)
        fixed = self._replace(observations, [agents[k] for k in bad], chosen[bad], allowed[bad])
        out = dict(actions)
        for k, a in zip(bad.tolist(), fixed.tolist()):
            out[agents[k]] = int(a)
        return out

    def _replace(self, observations: Mapping[str, Any], agents: list[str], chosen: np.ndarray,
                 allowed: np.ndarray) -> np.ndarray:
        """The best allowed action of each of ``agents`` by the policy's own scores, else the nearest turn."""
        for name in _SCORES:
            scores = getattr(self.policy, name, None)
            if callable(scores):
                got = scores({a: observations[a] for a in agents})
                s = np.stack([np.asarray(got[a], dtype=float).reshape(-1) for a in agents])
                return np.where(allowed, s, -np.inf).argmax(axis=1)
        return self.mask.nearest_allowed(chosen, allowed)

    # ------------------------------------------------------------------ the rest is the policy's
    def learn(self, observations, actions, rewards, next_observations, terminations, truncations, infos) -> None:
        self.policy.learn(observations, actions, rewards, next_observations, terminations, truncations, infos)

    def reset(self, observations, infos=None) -> None:
        self.policy.reset(observations, infos)

    def seed(self, seed: int | None) -> None:
        self.policy.seed(seed)

    def train(self, mode: bool = True) -> None:
        self.policy.train(mode)

    @property
    def training(self) -> bool:
        return bool(getattr(self.policy, "training", False))

    def save(self, path: str | Path) -> None:
        """Saves the wrapped policy (the mask holds nothing learned)."""
        self.policy.save(path)

    def load(self, path: str | Path) -> None:
        self.policy.load(path)

    def __getattr__(self, name: str) -> Any:  # the wrapped policy's own attributes (config, diagnostics...)
        if name == "policy":
            raise AttributeError(name)
        return getattr(self.policy, name)


def _is_layered(policy: Any) -> bool:
    from swarmpqa.learning.agent import LayeredQAgent

    return isinstance(policy, LayeredQAgent)
