"""Uniform random actions: the floor every other policy should beat (the paper's RA without learning)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from policies.common import check_seed, live_only
from swarmpqa.policy import PolicyBase


class RandomPolicy(PolicyBase):
    """Draws each live agent's action uniformly from ``Discrete(n_actions)`` with its own generator.

    The draw order follows the order of the observation dict, which the env keeps fixed, so a seeded
    policy on a seeded env is reproducible. ``train``/``learn`` change nothing. Bound to an ``env``, it
    answers only for agents still in ``env.agents`` (see :func:`policies.common.live_only`).
    """

    def __init__(self, n_actions: int, seed: int | None = None, env: Any = None) -> None:
        self.env = env
        if isinstance(n_actions, bool) or not isinstance(n_actions, (int, np.integer)) or n_actions < 1:
            raise ValueError(f"n_actions must be an int >= 1, got {n_actions!r}")
        self.n_actions = int(n_actions)
        self.seed(seed)

    def seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(check_seed(seed))

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> dict[str, int]:
        observations = live_only(self.env, observations)
        draws = self._rng.integers(self.n_actions, size=len(observations))
        return {a: int(d) for a, d in zip(observations, draws)}

    def save(self, path: str | Path) -> None:
        Path(path).mkdir(parents=True, exist_ok=True)
        (Path(path) / "random.json").write_text(json.dumps({"policy": "random", "n_actions": self.n_actions}))

    def load(self, path: str | Path) -> None:
        file = Path(path) / "random.json"
        try:
            meta = json.loads(file.read_text())
        except (OSError, ValueError) as err:
            raise ValueError(f"cannot read random-policy checkpoint {str(file)!r}: {err}") from err
        if meta.get("policy") != "random" or meta.get("n_actions") != self.n_actions:
            raise ValueError(f"checkpoint {str(file)!r} is for {meta}, not a random policy with "
                             f"n_actions={self.n_actions}")


def make(env: Any, seed: int | None = None, **options: Any) -> RandomPolicy:
    """Build a :class:`RandomPolicy` for ``env`` (the action count is read from its action space)."""
    if options:
        raise ValueError(f"random policy takes no options, got {sorted(options)}")
    agent = env.possible_agents[0]
    return RandomPolicy(int(env.action_space(agent).n), seed=seed, env=env)
