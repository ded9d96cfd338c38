"""The DQN's torch Q-network: an MLP whose weights are drawn from an explicit ``torch.Generator``.

Seeding the initialisation through a local generator (instead of ``torch.manual_seed``) keeps the
global torch RNG untouched, so two policies built with the same seed are identical whatever else ran.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn


class QNetwork(nn.Module):
    """``obs -> Q(obs, .)``: inputs rescaled to [-1, 1] by the observation bounds, then an MLP."""

    def __init__(self, low: np.ndarray, high: np.ndarray, n_actions: int, hidden: Sequence[int],
                 generator: torch.Generator) -> None:
        super().__init__()
        low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        finite = np.isfinite(low) & np.isfinite(high) & (high > low)
        centre, half = np.zeros_like(low), np.ones_like(low)
        centre[finite] = (low[finite] + high[finite]) / 2
        half[finite] = (high[finite] - low[finite]) / 2
        self.register_buffer("offset", torch.as_tensor(centre, dtype=torch.float32))
        self.register_buffer("scale", torch.as_tensor(half, dtype=torch.float32))
        layers: list[nn.Module] = []
        width = len(low)
        with torch.random.fork_rng(devices=[]):  # nn.Linear's own init draws from the global RNG
            for h in hidden:
                layers += [nn.Linear(width, int(h)), nn.ReLU()]
                width = int(h)
            layers.append(nn.Linear(width, n_actions))
        self.body = nn.Sequential(*layers)
        for layer in self.body:
            if isinstance(layer, nn.Linear):  # torch's default Linear init, from our generator
                nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
                bound = 1.0 / math.sqrt(layer.in_features)
                nn.init.uniform_(layer.bias, -bound, bound, generator=generator)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:  # (B, D) -> (B, A)
        return self.body((obs - self.offset) / self.scale)


def pick_device(name: str, field: str = "dqn.device") -> torch.device:
    """``"auto"``: the GPU when one is present, else the CPU; otherwise ``torch.device(name)``, which must be
    one this torch build and machine have (``ValueError`` naming ``field`` otherwise: a CUDA device on a
    CPU-only build would fail only at first use; a name that is not a string likewise)."""
    if not isinstance(name, str):
        raise ValueError(f"{field} must be a device name such as 'cpu', 'cuda' or 'auto', got {name!r}")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"{field} {name!r} is not a torch device: {err}") from err
    if device.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0 or (device.index is not None and device.index >= count):
            raise ValueError(f"{field} {name!r}: this torch sees {count} CUDA device(s) "
                             f"(CUDA build: {torch.version.cuda or 'no'})")
    elif device.type == "mps" and not (hasattr(torch.backends, "mps") and torch.backends.mps.is_available()):
        raise ValueError(f"{field} {name!r}: no MPS device here")
    elif device.type not in ("cpu", "cuda", "mps"):
        raise ValueError(f"{field} {name!r}: only cpu, cuda and mps devices are supported")
    return device
