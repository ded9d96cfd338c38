"""Saving and loading a :class:`~swarmpqa.learning.agent.LayeredQAgent`.

A checkpoint is a directory with two files, each written atomically (temp file + ``os.replace``):

* ``layered_q.npz`` -- the arrays: ``behaviours.q`` / ``behaviours.n`` (all behaviour tables) and, for
  a learned coordinator, ``coordinator.q`` / ``coordinator.n``;
* ``layered_q.json`` -- format tag, the learner config, the env geometry it was built for, agent names,
  behaviours and state counts, array shapes, package versions, the generators' states (so a loaded
  learner continues the same random stream) and the SHA-256 of the ``.npz``.

:func:`load_agent` checks all of it against the receiving agent and raises ``ValueError`` naming what
is corrupt or does not match (a different config field, another env geometry, a truncated file).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import zipfile
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "swarmpqa.layered_q/1"
ARRAYS = "layered_q.npz"
META = "layered_q.json"


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _arrays(agent: Any) -> dict[str, np.ndarray]:
    out = {"behaviours.q": agent.qtable.q, "behaviours.n": agent.qtable.n}
    if agent.coordinator.learns:
        out["coordinator.q"] = agent.coordinator.qtable.q
        out["coordinator.n"] = agent.coordinator.qtable.n
    return out


def _generators(agent: Any) -> list[np.random.Generator]:
    """The distinct generators of the agent (its behaviours share one), in a fixed order."""
    gens = [s.rng for s in agent.strategies]
    if agent.coordinator.learns:
        gens.append(agent.coordinator.strategy.rng)
    return list({id(g): g for g in gens}.values())


def _meta(agent: Any) -> dict[str, Any]:
    return {
        "config": agent.config.to_dict(),
        "geometry": agent.geometry.to_dict(),
        "agents": list(agent.agent_names),
        "behaviours": list(agent.behaviours),
        "state_counts": {b: d.n_states for b, d in zip(agent.behaviours, agent.discretisers)},
    }


def save_agent(agent: Any, path: str | Path) -> None:
    """Write ``agent``'s tables and metadata into directory ``path`` (created if needed)."""
    root = Path(path)
    root.mkdir(parents=True, exist_ok=True)
    arrays = _arrays(agent)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    blob = buf.getvalue()
    meta = {
        "format": FORMAT,
        **_meta(agent),
        "shapes": {k: list(v.shape) for k, v in arrays.items()},
        "pretrained": bool(agent.pretrained),
        "seed": agent._seed,
        "generators": [g.bit_generator.state for g in _generators(agent)],
        "versions": {p: _version(p) for p in ("swarmpqa", "numpy")},
        "sha256": hashlib.sha256(blob).hexdigest(),
    }
    _atomic_write(root / ARRAYS, blob)
    _atomic_write(root / META, json.dumps(meta, indent=1, sort_keys=True).encode())


def _diff(saved: Any, mine: Any, prefix: str) -> list[str]:
    if isinstance(saved, dict) and isinstance(mine, dict):
        keys = sorted(set(saved) | set(mine))
        return [d for k in keys for d in _diff(saved.get(k), mine.get(k), f"{prefix}.{k}")]
    return [] if saved == mine else [f"{prefix} (saved {saved!r}, this learner {mine!r})"]


def load_agent(agent: Any, path: str | Path) -> None:
    """Load what :func:`save_agent` wrote into ``agent`` (which must be built for the same setup)."""
    root = Path(path)
    meta_file, arr_file = root / META, root / ARRAYS
    try:
        meta = json.loads(meta_file.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"cannot read layered-Q checkpoint metadata {str(meta_file)!r}: {err}") from err
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{str(meta_file)!r} is not a {FORMAT} checkpoint (format {got!r})")
    mismatch = _diff({k: meta.get(k) for k in ("config", "geometry", "agents", "behaviours", "state_counts")},
                     _meta(agent), "checkpoint")
    if mismatch:
        raise ValueError(f"checkpoint {str(root)!r} does not match this learner: " + "; ".join(mismatch[:6]))
    try:
        blob = arr_file.read_bytes()
    except OSError as err:
        raise ValueError(f"cannot read layered-Q checkpoint arrays {str(arr_file)!r}: {err}") from err
    if hashlib.sha256(blob).hexdigest() != meta.get("sha256"):
        raise ValueError(f"{str(arr_file)!r} is corrupt (checksum differs from {META})")
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise ValueError(f"{str(arr_file)!r} is corrupt: {err}") from err
    expected = _arrays(agent)
    if set(arrays) != set(expected):
        raise ValueError(f"{str(arr_file)!r} holds arrays {sorted(arrays)}, expected {sorted(expected)}")
    agent.qtable.load_state_dict(arrays["behaviours.q"], arrays["behaviours.n"], "behaviours")
    if agent.coordinator.learns:
        agent.coordinator.qtable.load_state_dict(arrays["coordinator.q"], arrays["coordinator.n"],
                                                 "coordinator")
    gens, states = _generators(agent), meta.get("generators") or []
    if len(states) == len(gens):
        for g, st in zip(gens, states):
            try:
                g.bit_generator.state = st
            except (TypeError, ValueError, KeyError) as err:
                raise ValueError(f"{str(meta_file)!r} holds a bad generator state: {err}") from err
    agent.pretrained = bool(meta.get("pretrained", False))
    agent.reset()
