"""The options of :meth:`SwarmEnv.reset <swarmpqa.env.SwarmEnv.reset>`, checked before anything changes.

``keep_map`` (a bool: keep the obstacles, redraw starts and goals), ``start_distance`` (a number > 0:
start about this far from the goal, the paper's curriculum), ``starts`` and ``goals`` ((n, 2) arrays)
and ``headings`` ((n,) radians).

:func:`parse_reset_options` checks everything that does not depend on the map: types, shapes, finite
values, starts whose robot disc lies inside the walls and that do not overlap each other, goals inside
the arena. :func:`check_on_map` checks what does: starts whose disc and goals that lie off every
obstacle. The env calls the first before its generator moves and the second on the map the reset will
use (the kept one, before the generator moves, or the new one, with the generator's state put back on
failure), so a rejected reset leaves the env as it was.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmpqa import validation as check
from swarmpqa.config import SwarmConfig
from swarmpqa.world.geometry import Obstacle, obstacle_clearance

KNOWN = ("keep_map", "start_distance", "starts", "goals", "headings")
# what an unknown key gets: "raise" (the default: a misspelt option must not be ignored) or "warn" (for
# callers that pass options of their own, as PettingZoo's API test does with ``{"options": 1}``)
UNKNOWN_KEYS = ("raise", "warn")


@dataclass(frozen=True)
class ResetOptions:
    """Checked reset options (``None`` where not given)."""

    keep_map: bool = False
    start_distance: float | None = None
    starts: np.ndarray | None = None
    goals: np.ndarray | None = None
    headings: np.ndarray | None = None


def _array(options: Mapping[str, Any], key: str, shape: tuple[int, ...]) -> np.ndarray | None:
    value = options.get(key)
    if value is None:
        return None
    what = f"reset option {key!r}"
    if isinstance(value, (str, bytes, Mapping)):
        raise ValueError(f"{what} must be a finite array of shape {shape}, got {type(value).__name__}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as err:  # ragged nested lists
        raise ValueError(f"{what} must be a finite array of shape {shape}: {err}") from err
    if arr.dtype.kind not in "iuf":  # bools, strings and objects are no coordinates
        raise ValueError(f"{what} must hold numbers (got dtype {arr.dtype}), shape {shape}")
    arr = arr.astype(float)
    if arr.shape != shape or not np.isfinite(arr).all():
        raise ValueError(f"{what} must be a finite array of shape {shape}, got shape {arr.shape}"
                         + ("" if arr.shape != shape else " with non-finite values"))
    return arr


def parse_reset_options(options: Mapping[str, Any] | None, config: SwarmConfig,
                        unknown_keys: str = "raise") -> ResetOptions:
    """Check ``options`` against ``config`` (everything that does not need the map); see the module doc.

    A key outside :data:`KNOWN` raises ``ValueError`` (``unknown_keys="raise"``) or is ignored with a
    warning (``"warn"``)."""
    if options is None:
        return ResetOptions()
    if not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a mapping (dict) or None, got {type(options).__name__}")
    unknown = sorted(str(k) for k in set(options) - set(KNOWN))
    if unknown and unknown_keys == "raise":
        raise ValueError(f"unknown reset options {unknown}; known: {sorted(KNOWN)} (an env made with "
                         "unknown_reset_options='warn' ignores them with a warning)")
    if unknown:
        warnings.warn(f"ignoring unknown reset options {unknown}; known: {sorted(KNOWN)}", stacklevel=3)
    n = config.scenario.n_agents
    keep = options.get("keep_map", False)
    keep = False if keep is None else check.boolean(keep, "reset option 'keep_map'")
    dist = options.get("start_distance")
    if dist is not None:
        dist = check.number(dist, "reset option 'start_distance'", lo=0, lo_open=True)
    starts, goals = _array(options, "starts", (n, 2)), _array(options, "goals", (n, 2))
    headings = _array(options, "headings", (n,))
    w, h, r = config.world.width, config.world.height, config.robot.radius
    if starts is not None:
        out = np.flatnonzero((starts < r).any(axis=1) | (starts[:, 0] > w - r) | (starts[:, 1] > h - r))
        if len(out):
            i = int(out[0])
            raise ValueError(f"reset option 'starts' row {i} {starts[i].tolist()} puts robot_{i} outside the "
                             f"arena: a start must be at least the robot radius {r:g} inside [0, {w:g}] x [0, {h:g}]")
        if n > 1:
            d = np.linalg.norm(starts[:, None, :] - starts[None], axis=-1)
            d[np.diag_indices(n)] = np.inf
            i, j = np.unravel_index(int(d.argmin()), d.shape)
            if d[i, j] < 2 * r:
                raise ValueError(f"reset option 'starts' puts robot_{min(i, j)} and robot_{max(i, j)} "
                                 f"{d[i, j]:.3g} apart: starts must be at least two radii ({2 * r:g}) apart")
    if goals is not None:
        out = np.flatnonzero((goals < 0).any(axis=1) | (goals[:, 0] > w) | (goals[:, 1] > h))
        if len(out):
            i = int(out[0])
            raise ValueError(f"reset option 'goals' row {i} {goals[i].tolist()} lies outside the arena "
                             f"[0, {w:g}] x [0, {h:g}]")
    return ResetOptions(keep, dist, starts, goals, headings)


def check_on_map(opts: ResetOptions, obstacles: list[Obstacle], config: SwarmConfig, new_map: bool) -> None:
    """Reject starts whose robot disc overlaps an obstacle and goals inside one (``ValueError``).

    ``new_map`` says that the obstacles were drawn by this reset (the message then suggests ``keep_map``).
    """
    r = config.robot.radius
    for key, arr, margin in (("starts", opts.starts, r), ("goals", opts.goals, 0.0)):
        if arr is None or not obstacles:
            continue
        gap = obstacle_clearance(obstacles, arr)
        bad = np.flatnonzero(gap < margin)
        if len(bad):
            i = int(bad[0])
            hint = "" if not new_map else " (the map is new on this reset: pass keep_map=True to keep the last one)"
            what = "robot's disc overlaps" if key == "starts" else "goal lies inside"
            raise ValueError(f"reset option {key!r} row {i} {arr[i].tolist()}: the {what} an obstacle "
                             f"(clearance {gap[i]:.3g}){hint}")
