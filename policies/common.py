"""Helpers shared by the policies: env introspection, action mapping and a plain rollout loop.

Everything here is numpy only (no torch), so the classical policies stay importable without extras.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from swarmpqa.layout import ObsLayout


def unwrap(env: Any) -> Any:
    """The innermost swarm env below PettingZoo/SuperSuit wrappers (``env.unwrapped`` where present)."""
    base = getattr(env, "unwrapped", env)
    return base if hasattr(base, "config") else env


def env_config(env: Any) -> Any:
    """The env's :class:`swarmpqa.config.SwarmConfig`; a clear error when ``env`` is not a swarm env."""
    cfg = getattr(unwrap(env), "config", None)
    if cfg is None:
        raise ValueError(f"env {type(env).__name__} has no swarm config (expected a swarmpqa SwarmEnv)")
    return cfg


def obs_layout(env: Any) -> ObsLayout:
    """The named observation layout of ``env`` (``env.obs_layout`` or rebuilt from its config)."""
    layout = getattr(unwrap(env), "obs_layout", None)
    return layout if isinstance(layout, ObsLayout) else ObsLayout.from_config(env_config(env))


def turn_angles(env: Any) -> np.ndarray:
    """The action table: turn angle of each discrete action, radians, ``+`` = left. Shape ``(n_actions,)``."""
    return np.asarray(env_config(env).robot.turn_angles, dtype=float)


def agent_names(env: Any) -> list[str]:
    """``possible_agents`` of ``env`` in their fixed order."""
    return list(getattr(env, "possible_agents", None) or unwrap(env).possible_agents)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles into ``[-pi, pi)``."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def nearest_action(angles: Sequence[float], desired: float, allowed: np.ndarray | None = None) -> int:
    """Index of the action whose turn angle is closest (on the circle) to ``desired`` radians.

    ``allowed`` (bool mask over actions) restricts the choice; an all-false mask is ignored, since the
    robot must act anyway. Ties go to the lower index (so "straight" wins over equal turns).
    """
    dist = np.abs(wrap_angle(np.asarray(angles, dtype=float) - desired))
    if allowed is not None and np.any(allowed):
        dist = np.where(allowed, dist, np.inf)
    return int(np.argmin(dist))


def stack(observations: Mapping[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    """Agent names and their observations stacked into one ``(n_live, obs_dim)`` float32 array."""
    names = list(observations)
    if not names:
        return names, np.zeros((0, 0), dtype=np.float32)
    return names, np.stack([np.asarray(observations[a], dtype=np.float32) for a in names])


def live_only(env: Any, observations: Mapping[str, Any]) -> Mapping[str, Any]:
    """The entries of ``observations`` whose agent is still in ``env.agents``.

    After a step the env returns observations for every agent that acted, including the ones that just
    finished and left ``env.agents``; a loop that feeds those straight back into ``act`` would then
    send actions for finished robots, which the env rejects. Policies bound to an env call this so they
    answer only for live agents. ``env=None``, and an env with no live agents at all (not reset yet,
    or the episode is over, when no loop acts anyway), keep everything.
    """
    agents = getattr(env, "agents", None) if env is not None else None
    if not agents:
        return observations
    live = set(agents)
    return {a: o for a, o in observations.items() if a in live}


MAX_WIDTH = 65_536  # units of one hidden layer
MAX_LAYER_WEIGHTS = 2**26  # weights between the hidden layers, all together (256 MiB of float32)


def layer_widths(value: Any, name: str) -> tuple[int, ...]:
    """A network's hidden layer widths, checked before anything is allocated: 1 to 16 layers of 1 to
    :data:`MAX_WIDTH` units, and at most :data:`MAX_LAYER_WEIGHTS` weights between consecutive layers in
    all (``(65536, 65536)`` alone would be 17 GB); ``ValueError`` naming ``name`` otherwise."""
    from swarmpqa import validation as check

    widths = check.sequence(value, name, lambda x, n: check.integer(x, n, lo=1, hi=MAX_WIDTH), min_len=1, max_len=16,
                            what="layer widths")
    weights = sum(a * b for a, b in zip(widths, widths[1:]))
    if weights > MAX_LAYER_WEIGHTS:
        raise ValueError(f"{name} {list(widths)} would hold {weights:,} weights between its layers; at most "
                         f"{MAX_LAYER_WEIGHTS:,} (256 MiB of float32)")
    return tuple(widths)


def check_seed(seed: Any) -> int | None:
    """Validate a policy seed: ``None`` or a non-negative int."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be None or an int >= 0, got {seed!r}")
    return int(seed)


def rollout(env: Any, policy: Any, episodes: int = 1, seed: int | None = 0, learn: bool = False,
            reset_options: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """Run ``episodes`` full episodes of ``policy`` on ``env`` and summarise each.

    Episode ``i`` is reset with ``seed + i`` (or unseeded when ``seed`` is None). With ``learn`` the
    policy's :meth:`learn` is called after every parallel step. Returns one dict per episode with
    ``steps`` (parallel steps), ``agent_steps``, ``return`` (mean over agents of the summed reward),
    ``success`` / ``collision`` / ``timeout`` (fractions of the agents), ``outcomes`` (agent -> outcome)
    and ``steps_per_s`` (agent-steps per second, policy and env together).
    """
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    out = []
    for ep in range(episodes):
        obs, infos = env.reset(seed=None if seed is None else seed + ep,
                               options=dict(reset_options) if reset_options else None)
        policy.reset(obs, infos)
        returns = dict.fromkeys(agent_names(env), 0.0)
        outcomes: dict[str, str | None] = dict.fromkeys(returns, None)
        steps = agent_steps = 0
        t0 = time.perf_counter()
        while env.agents:
            actions = policy.act(live_only(env, obs), infos)
            nxt, rew, term, trunc, infos = env.step(actions)
            if learn:
                policy.learn(obs, actions, rew, nxt, term, trunc, infos)
            for a, r in rew.items():
                returns[a] += float(r)
            for a in actions:
                info = infos.get(a, {})
                if term.get(a) or trunc.get(a):
                    outcomes[a] = info.get("outcome") or ("timeout" if trunc.get(a) else "collision")
            steps += 1
            agent_steps += len(actions)
            obs = nxt
        dt = max(time.perf_counter() - t0, 1e-9)
        n = max(len(outcomes), 1)
        out.append({
            "steps": steps, "agent_steps": agent_steps,
            "return": float(np.mean(list(returns.values()))),
            "success": sum(o == "goal" for o in outcomes.values()) / n,
            "collision": sum(o == "collision" for o in outcomes.values()) / n,
            "timeout": sum(o == "timeout" for o in outcomes.values()) / n,
            "outcomes": outcomes, "steps_per_s": agent_steps / dt,
        })
    return out


def summarise(results: Iterable[Mapping[str, Any]]) -> dict[str, float]:
    """Mean of the numeric fields of :func:`rollout` results."""
    results = list(results)
    keys = ("steps", "return", "success", "collision", "timeout", "steps_per_s")
    return {k: float(np.mean([r[k] for r in results])) for k in keys}


def save_config(path: str | Path, policy: str, config: Any) -> None:
    """Write a policy that learns nothing as its config: ``path/<policy>.json``."""
    Path(path).mkdir(parents=True, exist_ok=True)
    (Path(path) / f"{policy}.json").write_text(json.dumps({"policy": policy, "config": asdict(config)}))


def check_config(path: str | Path, policy: str, config: Any) -> None:
    """Read what :func:`save_config` wrote and check it is ``config`` (a policy that learns nothing loads
    only its own settings); an unreadable file or another config is a ``ValueError`` naming the file."""
    file = Path(path) / f"{policy}.json"
    try:
        cfg = type(config)(**json.loads(file.read_text())["config"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"cannot read {policy} checkpoint {str(file)!r}: {err}") from err
    if cfg != config:
        raise ValueError(f"{policy} checkpoint {str(file)!r} has config {cfg}, this policy {config}")
