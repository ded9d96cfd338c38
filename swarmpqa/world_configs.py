"""Worlds of one batch that draw different maps: which config fields may differ between them.

A batched env steps every world with one set of rules -- the robots, sensors, rewards, step limit and
arena are the batch's -- but a world's *map* (its obstacles, and where its robots start and aim) is drawn
at its resets only. So worlds may differ in what draws the map and nothing else: the obstacle density,
shapes and sizes, and the scenario. That lets the runs of several study settings (a random field at 10 %
and at 20 %, a circle swap) fly as worlds of one :class:`~swarmpqa.vector.SwarmVectorEnv` and share
every batched step. A learner does not see these fields either (it reads the sensors, the robot and the
period rules), so learners of such worlds share one :class:`~swarmpqa.learning.batch.LearnerBatch`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from swarmpqa.config import SwarmConfig

# (section, field) of every config field that only a reset reads: what a world's map is drawn from
MAP_FIELDS: tuple[tuple[str, str], ...] = (
    ("world", "obstacle_density"), ("world", "obstacle_shapes"), ("world", "obstacle_size"), ("scenario", "name"))


def step_part(config: SwarmConfig) -> SwarmConfig:
    """``config`` with its :data:`MAP_FIELDS` at their defaults: what stepping a world (and a learner in it)
    depends on. Two worlds with equal step parts can share a batch."""
    sections = {}
    for section in dict.fromkeys(s for s, _ in MAP_FIELDS):
        part = getattr(config, section)
        default = type(part)()
        sections[section] = dataclasses.replace(part, **{f: getattr(default, f) for s, f in MAP_FIELDS if s == section})
    return dataclasses.replace(config, **sections)


def check_world_configs(config: SwarmConfig, world_configs: Sequence[SwarmConfig], num_worlds: int
                        ) -> list[SwarmConfig]:
    """``world_configs`` as a list of ``num_worlds`` configs, each differing from ``config`` in
    :data:`MAP_FIELDS` at most; ``ValueError`` naming the world and the first field that differs otherwise."""
    got = list(world_configs)
    if len(got) != num_worlds:
        raise ValueError(f"world_configs must hold one config per world ({num_worlds}), got {len(got)}")
    want = step_part(config)
    for w, c in enumerate(got):
        if not isinstance(c, SwarmConfig):
            raise ValueError(f"world_configs[{w}] must be a SwarmConfig, got {type(c).__name__}")
        mine = step_part(c)
        if mine != want:
            raise ValueError(f"world_configs[{w}] differs from the batch's config in {_first_difference(mine, want)}"
                             f"; worlds of one batch may differ only in {', '.join(f'{s}.{f}' for s, f in MAP_FIELDS)}")
    return got


def world_configs_from_options(config: SwarmConfig, world_options: Sequence[Mapping[str, Any]]) -> list[SwarmConfig]:
    """One config per mapping of flat options (``{"scenario": "doorway", "obstacle_density": 0.1}``), each
    ``config`` with those options changed; ``ValueError`` naming ``world_options[w]`` for anything else."""
    if isinstance(world_options, (str, bytes, Mapping)) or not isinstance(world_options, Sequence):
        raise ValueError(f"world_options must be a sequence of mappings (one per world), got "
                         f"{type(world_options).__name__}")
    out = []
    for w, options in enumerate(world_options):
        if not isinstance(options, Mapping):
            raise ValueError(f"world_options[{w}] must be a mapping of flat options, got {type(options).__name__}")
        try:
            out.append(config.replace(**options))
        except (TypeError, ValueError) as err:
            raise ValueError(f"world_options[{w}]: {err}") from None
    return out


def _first_difference(a: SwarmConfig, b: SwarmConfig) -> str:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if x == y:
            continue
        if dataclasses.is_dataclass(x):
            for g in dataclasses.fields(x):
                if getattr(x, g.name) != getattr(y, g.name):
                    return f"{f.name}.{g.name} ({getattr(x, g.name)!r} against {getattr(y, g.name)!r})"
        return f"{f.name} ({x!r} against {y!r})"
    return "nothing"
