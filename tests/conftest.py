"""Shared helpers of the tests: exact geometry and envs on hand-built maps, and a headless browser.

The helpers are handed out as session-scoped fixtures (``obstacle_distance``, ``walls``, ``overlaps``,
``layout_env``; pure functions, so hypothesis tests may use them too; ``browser_check`` for the
experiments' ``report.html``) so that test modules need not import this file.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from swarmpqa.config import SwarmConfig, config_from_kwargs
from swarmpqa.env import SwarmEnv
from swarmpqa.scenarios import Scenario
from swarmpqa.world.geometry import Obstacle

# CI runs a fixed set of fuzz examples (reproducible, never flaky); local runs keep exploring new ones
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


class ObstacleDistance:
    """Exact signed distances (negative inside) from points to every obstacle of a map, vectorised."""

    def __init__(self, obstacles: Sequence[Obstacle]) -> None:
        self.n = len(obstacles)
        self.circles = np.array([j for j, o in enumerate(obstacles) if o.vertices is None], dtype=np.int64)
        self.polys = np.array([j for j, o in enumerate(obstacles) if o.vertices is not None], dtype=np.int64)
        self.cc = np.array([obstacles[j].center for j in self.circles], float).reshape(-1, 2)
        self.cr = np.array([obstacles[j].radius for j in self.circles], float)
        verts = [np.asarray(obstacles[j].vertices, float) for j in self.polys]
        self.starts = np.cumsum([0] + [len(v) for v in verts[:-1]]).astype(np.int64)
        self.v = np.concatenate(verts) if verts else np.zeros((0, 2))
        self.e = np.concatenate([np.roll(v, -1, axis=0) - v for v in verts]) if verts else np.zeros((0, 2))
        self.nrm = np.stack([self.e[:, 1], -self.e[:, 0]], axis=1) / np.linalg.norm(self.e, axis=1, keepdims=True) \
            if verts else np.zeros((0, 2))
        self.e2 = (self.e * self.e).sum(axis=1)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(m, n_obstacles) signed distances of ``points`` (m, 2)."""
        p = np.asarray(points, float).reshape(-1, 2)
        out = np.empty((len(p), self.n))
        if len(self.circles):
            out[:, self.circles] = np.linalg.norm(p[:, None, :] - self.cc[None], axis=-1) - self.cr
        if len(self.polys):
            rel = p[:, None, :] - self.v[None]  # (m, E, 2)
            side = (rel * self.nrm).sum(-1)  # signed distance to each edge line
            t = np.clip((rel * self.e).sum(-1) / self.e2, 0.0, 1.0)
            seg = np.linalg.norm(rel - t[..., None] * self.e, axis=-1)  # distance to each edge segment
            inside = np.maximum.reduceat(side, self.starts, axis=1)
            outside = np.minimum.reduceat(seg, self.starts, axis=1)
            out[:, self.polys] = np.where(inside <= 0, inside, outside)
        return out


def wall_distances(points: np.ndarray, width: float, height: float) -> np.ndarray:
    """(m, 4) distances to the walls in the env's wall order: bottom, right, top, left."""
    p = np.asarray(points, float).reshape(-1, 2)
    return np.stack([p[:, 1], width - p[:, 0], height - p[:, 1], p[:, 0]], axis=1)


_LAST: list = [None, None]  # the obstacle list last measured and its ObstacleDistance


def _distance_of(obstacles: list[Obstacle]) -> ObstacleDistance:
    if _LAST[0] is not obstacles:
        _LAST[:] = [obstacles, ObstacleDistance(obstacles)]
    return _LAST[1]


def overlaps(env: SwarmEnv) -> dict[str, float]:
    """The deepest overlap of any robot still in the world into a wall, an obstacle and another robot."""
    cfg = env.config
    r = cfg.robot.radius
    live = np.flatnonzero(env.world.in_space)
    out = {"wall": 0.0, "obstacle": 0.0, "robot": 0.0}
    if not len(live):
        return out
    p = env.positions[live]
    out["wall"] = float(max((r - wall_distances(p, cfg.world.width, cfg.world.height)).max(), 0.0))
    if env.world.obstacles:
        out["obstacle"] = float(max((r - _distance_of(env.world.obstacles)(p)).max(), 0.0))
    if len(live) > 1:
        d = np.linalg.norm(p[:, None] - p[None], axis=-1)
        d[np.diag_indices(len(live))] = np.inf
        out["robot"] = float(max(2 * r - d.min(), 0.0))
    return out


class FixedLayout(Scenario):
    """A scenario whose map is exactly the given obstacles (no random clutter)."""

    name = "fixed"

    def __init__(self, obstacles: Sequence[Obstacle]) -> None:
        self.fixed = list(obstacles)

    def obstacles(self, config: SwarmConfig, rng: np.random.Generator) -> list[Obstacle]:
        return list(self.fixed)


def layout_env(obstacles: Sequence[Obstacle], starts, goals, headings=None, seed: int = 0, **options):
    """A reset env on a hand-built map with the robots placed exactly (``n_agents = len(starts)``).

    ``options`` are flat config options (``crash_ends_period=False, max_steps=50``).
    """
    starts = np.asarray(starts, float).reshape(-1, 2)
    n = len(starts)
    config = config_from_kwargs(n_agents=n, obstacle_density=0.0, **options)
    env = SwarmEnv(config, scenario=FixedLayout(obstacles))
    reset_options = {"starts": starts, "goals": np.asarray(goals, float).reshape(n, 2)}
    if headings is not None:
        reset_options["headings"] = np.asarray(headings, float).reshape(n)
    obs, infos = env.reset(seed=seed, options=reset_options)
    return env, obs


@pytest.fixture(scope="session")
def obstacle_distance():
    """``ObstacleDistance(obstacles)(points)`` -> (m, n_obstacles) signed distances."""
    return ObstacleDistance


@pytest.fixture(scope="session")
def walls():
    """``walls(points, width, height)`` -> (m, 4) distances to the bottom, right, top, left walls."""
    return wall_distances


@pytest.fixture(scope="session", name="overlaps")
def overlaps_fixture():
    """``overlaps(env)`` -> deepest overlap into a wall / an obstacle / a robot of the robots in the world."""
    return overlaps


@pytest.fixture(scope="session", name="layout_env")
def layout_env_fixture():
    """``layout_env(obstacles, starts, goals, headings, **flat_options)`` -> (env, obs) after reset."""
    return layout_env


# appended to a copy of the page under test: one console line naming every image that did not decode
_PROBE = ("<script>window.addEventListener('load', () => { const imgs = [...document.images]; "
          "const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt); "
          "console.log('REPORT-CHECK images=' + imgs.length + ' broken=' + bad.join(',')); });</script>")
_CONSOLE = re.compile(r':CONSOLE(?:\(\d+\)|:\d+)\] "(.*)", source: ')


def browser_check(page: Path, screenshot: Path, width: int = 1400, height: int = 2400) -> dict:
    """Open ``page`` in headless Chromium, save a ``screenshot`` and return ``{"images": n, "broken": [alt,
    ...], "console": [other console messages]}``. The page is opened as a copy with a probe script that
    lists the images that did not load (its content security policy widened for that script only);
    the page's own console messages (a blocked resource, a script error) come back in ``console``."""
    exe = next((shutil.which(n) for n in ("chromium", "chromium-browser") if shutil.which(n)), None)
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed; .ci/run installs Debian's chromium package")
        pytest.skip("chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)")
    text = page.read_text(encoding="utf-8")
    probe = page.with_name(f".probe-{page.name}")
    probe.write_text(text.replace("style-src 'unsafe-inline'", "style-src 'unsafe-inline'; script-src 'unsafe-inline'")
                     .replace("</body>", _PROBE + "</body>"), encoding="utf-8")
    try:
        res = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                              "--no-first-run", "--disable-extensions", f"--window-size={width},{height}",
                              f"--screenshot={screenshot}", "--enable-logging=stderr", "--v=0",
                              "--virtual-time-budget=10000", probe.resolve().as_uri()],
                             capture_output=True, text=True, timeout=180)
    finally:
        probe.unlink()
    messages = _CONSOLE.findall(res.stderr)
    checks = [m for m in messages if m.startswith("REPORT-CHECK")]
    assert len(checks) == 1, f"the probe did not report (exit {res.returncode}): {res.stderr[-3000:]}"
    found = dict(kv.split("=", 1) for kv in checks[0].split()[1:])
    return {"images": int(found["images"]), "broken": [b for b in found["broken"].split(",") if b],
            "console": [m for m in messages if not m.startswith("REPORT-CHECK")]}


@pytest.fixture(scope="session", name="browser_check")
def browser_check_fixture():
    """``browser_check(page, screenshot)`` -> ``{"images", "broken", "console"}`` (skips without chromium)."""
    return browser_check
