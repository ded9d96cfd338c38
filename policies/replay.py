"""A fixed-size numpy ring buffer of transitions, sampled with the owner's generator (torch-free)."""

from __future__ import annotations

import numpy as np


class ReplayBuffer:
    """Uniform experience replay over ``(obs, action, reward, next_obs, done)``.

    Arrays are preallocated (``capacity`` rows, ``float32`` observations); once full the oldest rows
    are overwritten. ``done`` is 1 only for a true termination (goal or crash): a time-limit truncation
    still bootstraps from ``next_obs``.
    """

    def __init__(self, capacity: int, obs_dim: int, rng: np.random.Generator) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise ValueError(f"replay capacity must be an int >= 1, got {capacity!r}")
        self.capacity, self.rng = capacity, rng
        self.obs = np.zeros((capacity, obs_dim), np.float32)        # (N, D)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)   # (N, D)
        self.actions = np.zeros(capacity, np.int64)                 # (N,)
        self.rewards = np.zeros(capacity, np.float32)               # (N,)
        self.dones = np.zeros(capacity, np.float32)                 # (N,)
        self.size = self.pos = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray,
            dones: np.ndarray) -> None:
        """Append a batch of ``m`` transitions (``obs`` shape ``(m, D)``)."""
        m = len(actions)
        idx = (self.pos + np.arange(m)) % self.capacity
        self.obs[idx], self.next_obs[idx] = obs, next_obs
        self.actions[idx], self.rewards[idx], self.dones[idx] = actions, rewards, dones
        self.pos = int((self.pos + m) % self.capacity)
        self.size = int(min(self.size + m, self.capacity))

    def sample(self, batch_size: int) -> tuple[np.ndarray, ...]:
        """``batch_size`` transitions drawn uniformly with replacement."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = self.rng.integers(self.size, size=batch_size)
        return self.obs[idx], self.actions[idx], self.rewards[idx], self.next_obs[idx], self.dones[idx]
