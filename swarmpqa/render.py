"""Frames, trajectory pictures and GIFs of the swarm world.

Imported lazily by :meth:`SwarmEnv.render`, so the env itself needs neither Pillow nor matplotlib until
something is drawn. Frames are drawn with Pillow (fast, no figure machinery); trajectory pictures with
matplotlib (Agg backend, for files).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


def _pil():
    try:
        from PIL import Image, ImageDraw
    except ImportError as err:  # pragma: no cover - pillow is a core dependency
        raise ImportError("rendering needs Pillow: pip install pillow") from err
    return Image, ImageDraw


def _require_reset(env: Any) -> None:
    if getattr(env, "world", None) is None:
        raise RuntimeError("call reset() before rendering: the env has no world yet")


def frame(env: Any, scale: float = 1.0) -> np.ndarray:
    """An ``(H, W, 3)`` uint8 picture of the env's current state (y axis pointing up)."""
    _require_reset(env)
    Image, ImageDraw = _pil()
    cfg = env.config
    W, H = int(cfg.world.width * scale), int(cfg.world.height * scale)
    img = Image.new("RGB", (W, H), (250, 250, 250))
    d = ImageDraw.Draw(img)

    def pt(x: float, y: float) -> tuple[float, float]:
        return x * scale, H - y * scale

    for ob in env.world.obstacles:
        if ob.vertices is None:
            (x, y), r = pt(*ob.center), ob.radius * scale
            d.ellipse([x - r, y - r, x + r, y + r], fill=(90, 90, 90))
        else:
            d.polygon([pt(*v) for v in ob.vertices], fill=(90, 90, 90))
    r = cfg.robot.radius * scale
    rays = np.asarray(cfg.sensors.ray_angles)
    for i, _ in enumerate(env.possible_agents):
        col = _COLORS[i % len(_COLORS)]
        gx, gy = pt(*env.goals[i])
        g = cfg.robot.goal_radius * scale
        d.ellipse([gx - g, gy - g, gx + g, gy + g], outline=col, width=2)
        x, y = pt(*env.world.positions[i])
        live = bool(env.world.in_space[i])
        d.ellipse([x - r, y - r, x + r, y + r], fill=col if live else None, outline=col)
        if live:
            h = env.world.headings[i]
            for a in rays:
                ex, ey = pt(*(env.world.positions[i] + (cfg.robot.radius + 12) * np.array(
                    [np.cos(h + a), np.sin(h + a)])))
                d.line([x, y, ex, ey], fill=(200, 200, 200), width=1)
            hx, hy = pt(*(env.world.positions[i] + 1.6 * cfg.robot.radius * np.array([np.cos(h), np.sin(h)])))
            d.line([x, y, hx, hy], fill=(0, 0, 0), width=2)
    return np.asarray(img)


def show(img: np.ndarray, viewer: Any = None) -> Any:
    """Show a frame in a matplotlib window (``render_mode="human"``); returns the viewer to reuse."""
    import matplotlib.pyplot as plt

    if viewer is None:
        plt.ion()
        fig, ax = plt.subplots()
        ax.axis("off")
        viewer = (fig, ax.imshow(img))
    else:
        viewer[1].set_data(img)
    viewer[0].canvas.draw_idle()
    plt.pause(0.001)
    return viewer


def close(viewer: Any) -> None:
    import matplotlib.pyplot as plt

    plt.close(viewer[0])


def save_gif(frames: Sequence[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Write ``frames`` (uint8 HxWx3 arrays) as an animated GIF, atomically."""
    Image, _ = _pil()
    if not frames:
        raise ValueError("save_gif needs at least one frame")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.gif")
    imgs = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    imgs[0].save(tmp, save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
    tmp.replace(path)
    return path


def plot_trajectories(obstacles: Sequence[Any], trajectories: np.ndarray, goals: np.ndarray,
                      path: str | Path, world_size: tuple[float, float] = (600.0, 400.0),
                      title: str | None = None, radius: float | None = None) -> Path:
    """Draw obstacles, each robot's flown path ((T, n, 2) array, NaN-free) and goals into a PNG.

    Drawn on a bare :class:`matplotlib.figure.Figure` (no pyplot), so the caller's backend, open
    windows and interactive state are left alone.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon

    traj = np.asarray(trajectories, float)
    if traj.ndim == 2:
        traj = traj[:, None, :]
    goals = np.asarray(goals, float).reshape(-1, 2)
    w, h = world_size
    fig = Figure(figsize=(7.5, 7.5 * h / w))
    ax = fig.subplots()
    for ob in obstacles:
        if ob.vertices is None:
            ax.add_patch(Circle(ob.center, ob.radius, color="0.35"))
        else:
            ax.add_patch(Polygon(np.asarray(ob.vertices), closed=True, color="0.35"))
    for i in range(traj.shape[1]):
        col = np.array(_COLORS[i % len(_COLORS)]) / 255
        ax.plot(traj[:, i, 0], traj[:, i, 1], "-", color=col, lw=1.4)
        ax.plot(*traj[0, i], "o", color=col, ms=5)
        if radius:
            ax.add_patch(Circle(traj[-1, i], radius, fill=False, color=col))
        if i < len(goals):
            ax.plot(*goals[i], "*", color=col, ms=12, mec="k", mew=0.5)
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)
    return path


def plot_episode(env: Any, path: str | Path, title: str | None = None) -> Path:
    """The trajectory picture of the env's episode so far (``env.trajectory``).

    The env keeps no positions unless built with ``trajectory_steps > 0`` (its last that many steps).
    """
    _require_reset(env)
    if not len(env.trajectory):
        raise ValueError("env.trajectory is empty: build the env with trajectory_steps > 0 to record positions")
    return plot_trajectories(env.world.obstacles, np.asarray(env.trajectory), env.goals, path,
                             (env.config.world.width, env.config.world.height), title, env.config.robot.radius)
