"""Saving and loading a :class:`~swarmpqa.learning.agent.LayeredQAgent` as one transactional checkpoint.

The file format is :mod:`swarmpqa.checkpoint`'s, and generic: whatever named arrays and JSON metadata
:func:`agent_state` collects from the agent (today the behaviour tables ``behaviours.q`` /
``behaviours.n`` and, for a learned coordinator, ``coordinator.q`` / ``coordinator.n``; the metadata holds
the learner config, the env geometry, agent names, behaviours and state counts, package versions and
the generators' states, so a loaded learner continues the same random stream), in one file under one
checksum, saved so that a kill leaves the previous checkpoint or the new one. Only
:func:`agent_state` and :func:`_apply` know which arrays an agent has; the format does not.

:func:`load_agent` reads and checks everything first (the checksum, the format, the config, the env
geometry, every array's name, shape, dtype and values, the generator states) and raises
``ValueError`` naming what is corrupt or does not match; only then does it change the agent.
"""

from __future__ import annotations

import copy
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from swarmpqa.checkpoint import read_checkpoint, write_checkpoint
from swarmpqa.learning.config import LayeredQConfig

FORMAT = "swarmpqa.layered_q/2"
STEM = "layered_q"
_MATCH = ("config", "geometry", "agents", "behaviours", "state_counts")


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def _arrays(agent: Any) -> dict[str, np.ndarray]:
    out = {"behaviours.q": agent.qtable.q, "behaviours.n": agent.qtable.n}
    if agent.coordinator.learns:
        out["coordinator.q"] = agent.coordinator.qtable.q
        out["coordinator.n"] = agent.coordinator.qtable.n
    return out


def _generators(agent: Any) -> list[np.random.Generator]:
    """The distinct generators of the agent, in its fixed order."""
    return agent.generators()


def _identity(agent: Any) -> dict[str, Any]:
    """What a checkpoint must match to be loaded into ``agent``."""
    return {
        "config": agent.config.to_dict(),
        "geometry": agent.geometry.to_dict(),
        "agents": list(agent.agent_names),
        "behaviours": list(agent.behaviours),
        "state_counts": {b: d.n_states for b, d in zip(agent.behaviours, agent.discretisers)},
    }


def agent_state(agent: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(meta, arrays)``: everything a checkpoint of ``agent`` holds."""
    meta = {**_identity(agent), "pretrained": bool(agent.pretrained), "seed": agent._seed,
            "generators": [g.bit_generator.state for g in _generators(agent)],
            "versions": {p: _version(p) for p in ("swarmpqa", "numpy")}}
    return meta, _arrays(agent)


def save_agent(agent: Any, path: str | Path) -> None:
    """Write ``agent``'s checkpoint into directory ``path`` (created if needed)."""
    meta, arrays = agent_state(agent)
    write_checkpoint(path, STEM, FORMAT, meta, arrays)


def _diff(saved: Any, mine: Any, prefix: str) -> list[str]:
    if isinstance(saved, dict) and isinstance(mine, dict):
        keys = sorted(set(saved) | set(mine))
        return [d for k in keys for d in _diff(saved.get(k), mine.get(k), f"{prefix}.{k}")]
    return [] if saved == mine else [f"{prefix} (saved {saved!r}, this learner {mine!r})"]


def _config_record(where: str, saved: Any) -> dict[str, Any]:
    """A saved learner config in today's record (by section): checkpoints written before the sections hold
    it by flat field name, and load the same."""
    try:
        return LayeredQConfig.from_dict(saved).to_dict()
    except ValueError as err:
        raise ValueError(f"{where} holds a config that is not a LayeredQConfig: {err}") from None


def _check_arrays(where: str, arrays: dict[str, np.ndarray], expected: dict[str, np.ndarray]) -> None:
    if set(arrays) != set(expected):
        raise ValueError(f"{where} holds arrays {sorted(arrays)}, this learner has {sorted(expected)}")
    for name, ref in expected.items():
        arr = arrays[name]
        if arr.shape != ref.shape or arr.dtype != ref.dtype:
            raise ValueError(f"{where}: array {name!r} is {arr.dtype}{list(arr.shape)}, this learner has "
                             f"{ref.dtype}{list(ref.shape)}")
        if arr.dtype.kind == "f" and not np.isfinite(arr).all():
            raise ValueError(f"{where}: array {name!r} holds non-finite values")
        if name.endswith(".n") and (arr < 0).any():
            raise ValueError(f"{where}: array {name!r} holds negative visit counts")


def _check_generators(where: str, states: Any, gens: list[np.random.Generator]) -> list[dict]:
    if not isinstance(states, list) or len(states) != len(gens):
        raise ValueError(f"{where}: expected {len(gens)} generator states, got {states!r:.80}")
    for g, st in zip(gens, states):
        trial = copy.deepcopy(g.bit_generator)  # try the state on a copy: the agent is not touched yet
        try:
            trial.state = st
        except (TypeError, ValueError, KeyError) as err:
            raise ValueError(f"{where} holds a bad generator state: {err}") from err
    return states


def load_agent(agent: Any, path: str | Path) -> None:
    """Load what :func:`save_agent` wrote into ``agent`` (which must be built for the same setup)."""
    where = f"layered-Q checkpoint {str(path)!r}"
    meta, arrays = read_checkpoint(path, STEM, FORMAT)
    saved = {k: meta.get(k) for k in _MATCH}
    saved["config"] = _config_record(where, saved["config"])
    mismatch = _diff(saved, _identity(agent), "checkpoint")
    if mismatch:
        raise ValueError(f"{where} does not match this learner: " + "; ".join(mismatch[:6]))
    _check_arrays(where, arrays, _arrays(agent))
    states = _check_generators(where, meta.get("generators"), _generators(agent))
    if not isinstance(meta.get("pretrained"), bool):
        raise ValueError(f"{where}: 'pretrained' must be a bool, got {meta.get('pretrained')!r}")
    _apply(agent, arrays, states, meta["pretrained"])  # everything checked: nothing below can fail


def _apply(agent: Any, arrays: dict[str, np.ndarray], states: list[dict], pretrained: bool) -> None:
    for name, ref in _arrays(agent).items():
        ref[...] = arrays[name]
    for g, st in zip(_generators(agent), states):
        g.bit_generator.state = st
    agent.pretrained = pretrained
    agent.reset()
