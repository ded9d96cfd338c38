"""Torch modules and optimisers as named numpy arrays plus JSON, for :mod:`swarmpqa.checkpoint` files.

Nothing here unpickles: a module's state is its ``state_dict`` tensors as arrays (``<prefix>.<key>``;
entries that are not tensors, such as the batch size a ``TensorDictParams`` records, are structure, not
learned values: they are not saved, and a load keeps the receiving module's own);
an optimiser's is its per-parameter tensors (``<prefix>.<param index>.<key>``, e.g. Adam's ``exp_avg``)
as arrays and its ``param_groups`` (plain numbers and lists) as JSON. The ``*_state`` functions rebuild
state dicts from what a checkpoint holds and check every key, shape, dtype and value (finite) against
the receiving object first, raising ``ValueError`` that names what does not fit; they change nothing.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch


def module_arrays(prefix: str, module: torch.nn.Module) -> dict[str, np.ndarray]:
    """The module's state dict as arrays named ``<prefix>.<key>``."""
    return {f"{prefix}.{k}": v.detach().cpu().numpy().copy() for k, v in module.state_dict().items()
            if isinstance(v, torch.Tensor)}


def _tensor(where: str, name: str, arr: np.ndarray, ref: torch.Tensor, device: Any) -> torch.Tensor:
    want = str(ref.dtype).removeprefix("torch.")
    if tuple(arr.shape) != tuple(ref.shape) or arr.dtype.name != want:
        raise ValueError(f"{where}: {name!r} is {arr.dtype}{list(arr.shape)}, expected {want}{list(ref.shape)}")
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise ValueError(f"{where}: {name!r} holds non-finite values")
    return torch.from_numpy(np.ascontiguousarray(arr)).to(device)


def module_state(where: str, prefix: str, arrays: Mapping[str, np.ndarray], module: torch.nn.Module,
                 device: Any = "cpu") -> dict[str, torch.Tensor]:
    """A state dict for ``module`` from ``arrays`` (checked: same keys, shapes, dtypes; finite)."""
    mine = module.state_dict()
    tensors = {k for k, v in mine.items() if isinstance(v, torch.Tensor)}
    given = {k[len(prefix) + 1:] for k in arrays if k.startswith(prefix + ".")}
    if given != tensors:
        raise ValueError(f"{where}: {prefix} holds {sorted(given)}, expected {sorted(tensors)}")
    return {k: _tensor(where, f"{prefix}.{k}", arrays[f"{prefix}.{k}"], ref, device) if k in tensors else ref
            for k, ref in mine.items()}


def optimizer_arrays(prefix: str, optim: torch.optim.Optimizer) -> tuple[list[dict], dict[str, np.ndarray]]:
    """``(param_groups, arrays)`` of the optimiser: groups as JSON, per-parameter tensors as arrays."""
    sd = optim.state_dict()
    arrays = {f"{prefix}.{pid}.{key}": torch.as_tensor(v).detach().cpu().numpy().copy()
              for pid, st in sd["state"].items() for key, v in st.items()}
    groups = json.loads(json.dumps(sd["param_groups"]))  # fails loudly on anything that is not plain data
    return groups, arrays


def required_state(optim: torch.optim.Optimizer) -> set[str] | None:
    """The per-parameter state keys a stepped ``optim`` holds (Adam: step and both moments), or ``None`` for
    an optimiser this module does not know."""
    group = optim.param_groups[0] if optim.param_groups else {}
    if isinstance(optim, (torch.optim.Adam, torch.optim.AdamW)):
        return {"step", "exp_avg", "exp_avg_sq"} | ({"max_exp_avg_sq"} if group.get("amsgrad") else set())
    return None


def only_known(where: str, arrays: Mapping[str, np.ndarray], prefixes: Sequence[str]) -> None:
    """``ValueError`` when ``arrays`` hold an array under none of ``prefixes`` (a checkpoint of something else,
    or a tampered one: it would be ignored silently otherwise)."""
    unknown = sorted(k for k in arrays if not any(k == p or k.startswith(p + ".") for p in prefixes))
    if unknown:
        raise ValueError(f"{where} holds unknown arrays {unknown[:4]}")


def optimizer_state(where: str, prefix: str, groups: Any, arrays: Mapping[str, np.ndarray],
                    optim: torch.optim.Optimizer, device: Any = "cpu", stepped: bool = False) -> dict[str, Any]:
    """A state dict for ``optim`` from ``groups`` and ``arrays`` (checked against its parameters): every
    parameter's state complete (Adam's step and both moments) or none at all, and, when the checkpoint says
    the optimiser ``stepped``, present (a missing state would silently reset it)."""
    mine = optim.state_dict()
    ref_groups = mine["param_groups"]
    fits = isinstance(groups, list) and len(groups) == len(ref_groups) and all(
        isinstance(g, dict) and set(g) == set(r) and g["params"] == r["params"] for g, r in zip(groups, ref_groups))
    if not fits:
        raise ValueError(f"{where}: {prefix} parameter groups do not fit this optimiser")
    for g in groups:
        for key, val in g.items():
            if isinstance(val, float) and not math.isfinite(val):
                raise ValueError(f"{where}: {prefix} {key} = {val}")
    params = [p for group in optim.param_groups for p in group["params"]]
    ids = [pid for r in ref_groups for pid in r["params"]]
    state: dict[int, dict[str, torch.Tensor]] = {}
    seen = set()
    for pid, p in zip(ids, params):
        keys = sorted(k.rsplit(".", 1)[1] for k in arrays if k.startswith(f"{prefix}.{pid}."))
        if not keys:
            continue
        entry = {}
        for key in keys:
            name = f"{prefix}.{pid}.{key}"
            arr = arrays[name]
            seen.add(name)
            if key == "step":
                if arr.shape != () or not np.isfinite(arr) or arr < 0:
                    raise ValueError(f"{where}: {name!r} must be a finite count >= 0")
                entry[key] = torch.tensor(float(arr), dtype=torch.float32)
            else:
                entry[key] = _tensor(where, name, arr, p.detach(), device)
        state[pid] = entry
    extra = sorted(k for k in arrays if k.startswith(prefix + ".") and k not in seen)
    if extra:
        raise ValueError(f"{where}: {prefix} holds state for unknown parameters {extra[:4]}")
    need = required_state(optim)
    if state and len(state) != len(ids):
        raise ValueError(f"{where}: {prefix} holds state for {len(state)} of its {len(ids)} parameters")
    if need is not None:
        for pid, entry in state.items():
            missing = sorted(need - set(entry))
            if missing or set(entry) - need:
                raise ValueError(f"{where}: {prefix} state of parameter {pid} has keys {sorted(entry)}, "
                                 f"expected {sorted(need)}")
    if stepped and ids and not state:
        raise ValueError(f"{where}: {prefix} was stepped but its state is missing (it would start afresh)")
    return {"state": state, "param_groups": groups}
