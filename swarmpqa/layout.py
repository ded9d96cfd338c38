"""The named layout of one agent's flat observation vector.

Every agent observes a flat ``float32`` vector; :class:`ObsLayout` names its slices so that code never
hard-codes offsets::

    layout = env.obs_layout
    parts = layout.split(obs)          # works on (D,) and on batches (..., D)
    parts["ranges"]                    # (..., n_rays) rim-to-hit distance / max_range, in [0, 1]
    parts["ranges"][..., layout.front_rays]   # the front readings (within 90 degrees of the heading)

Rays are ordered as ``config.sensors.ray_angles``: index 0 is the rightmost, the last the leftmost; with
the ``"paper"`` sensor layout the first and last are the two rear rays and ``front_rays`` is ``(1, ..., 5)``.

Slices, in order:

============== ===================== =============================================================
name           width                 meaning
============== ===================== =============================================================
``ranges``     ``n_rays``            sonar reading (rim-to-hit distance) / ``max_range``; 1 = nothing
``hit_kind``   ``n_rays``            what each ray hit: 0 nothing, 1 wall, 2 obstacle, 3 robot
``heading``    2                     cos, sin of the world-frame heading (the paper's direction)
``speed``      1                     distance actually moved last step / ``step_length`` (0 at reset)
``goal``       3                     cos, sin of the goal bearing relative to the heading (positive
                                     = to the left), goal distance / arena diagonal
``neighbors``  ``4 * k_neighbors``   per nearest robot (nearest first): relative x (ahead), y (left),
                                     relative vx, vy in the robot's frame; positions / neighbor_range,
                                     velocities / step_length; zeros where the mask is 0
``neighbor_mask`` ``k_neighbors``    1 where the neighbour slot holds a robot within neighbor_range
============== ===================== =============================================================
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from swarmpqa.codes import OBS_PARTS
from swarmpqa.config import SwarmConfig


@dataclass(frozen=True)
class ObsLayout:
    """Offsets of the named parts of an observation vector, with their bounds.

    ``ray_angles`` (radians, right to left) and ``front_rays`` (indices of the rays within 90 degrees of
    the heading) come from :class:`~swarmpqa.config.SensorConfig`, which owns the sensor layouts.
    """

    n_rays: int
    k_neighbors: int
    ray_angles: tuple[float, ...]
    max_range: float
    front_rays: tuple[int, ...]

    @classmethod
    def from_config(cls, config: SwarmConfig) -> ObsLayout:
        s = config.sensors
        return cls(s.n_rays, s.k_neighbors, s.ray_angles, s.max_range, s.front_rays)

    @property
    def widths(self) -> dict[str, int]:
        # in the order of swarmpqa.codes.OBS_PARTS: ranges, hit_kind, heading, speed, goal, neighbors, neighbor_mask
        sizes = (self.n_rays, self.n_rays, 2, 1, 3, 4 * self.k_neighbors, self.k_neighbors)
        return dict(zip(OBS_PARTS, sizes, strict=True))

    @property
    def slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name, w in self.widths.items():
            out[name] = slice(start, start + w)
            start += w
        return out

    @property
    def size(self) -> int:
        return sum(self.widths.values())

    def split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Named views of ``obs`` (shape ``(..., size)``); ``neighbors`` is reshaped to ``(..., k, 4)``."""
        obs = np.asarray(obs)
        if obs.shape[-1] != self.size:
            raise ValueError(f"observation has width {obs.shape[-1]}, layout expects {self.size}")
        parts = {name: obs[..., sl] for name, sl in self.slices.items()}
        parts["neighbors"] = parts["neighbors"].reshape(obs.shape[:-1] + (self.k_neighbors, 4))
        return parts

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of every entry, for the ``Box`` observation space."""
        lo, hi = np.empty(self.size, np.float32), np.empty(self.size, np.float32)
        sl = self.slices
        spec: Mapping[str, tuple[float, float]] = {
            "ranges": (0.0, 1.0),
            "hit_kind": (0.0, 3.0),
            "heading": (-1.0, 1.0),
            "speed": (0.0, 2.0),
            "goal": (-1.0, 1.0),
            "neighbors": (-2.0, 2.0),
            "neighbor_mask": (0.0, 1.0),
        }
        for name, (a, b) in spec.items():
            lo[sl[name]], hi[sl[name]] = a, b
        lo[sl["goal"].stop - 1] = 0.0  # distance part of goal
        # relative velocity of two robots can reach twice the step length per step, plus pushes
        nb = sl["neighbors"]
        idx = np.arange(nb.start, nb.stop)
        vel = ((idx - nb.start) % 4) >= 2
        lo[idx[vel]], hi[idx[vel]] = -3.0, 3.0
        return lo, hi
