"""Frames, trajectory pictures and GIFs of the swarm world.

Imported lazily by :meth:`SwarmEnv.render`, so the env itself needs neither Pillow nor matplotlib until
something is drawn. Frames are drawn with Pillow (fast, no figure machinery); trajectory pictures with
matplotlib (Agg backend, for files).

One marker vocabulary (:data:`MARKERS`) serves the trajectory picture and the episode GIF alike, each
marker in the robot's colour: a square where a robot started, a star (black rim) at its goal, and where
its period ended a filled circle with a black rim (it reached its goal), a cross (collision) or a hollow
diamond (step limit). In a frame a robot still flying is a plain filled circle with its heading line.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


# marker name: (matplotlib marker, legend text); the outcomes are those of ``swarmpqa.codes.OUTCOMES``
MARKERS = {
    "start": ("s", "start"),
    "goal": ("*", "goal"),
    "reached": ("o", "reached its goal"),
    "collision": ("X", "collision"),
    "timeout": ("D", "step limit (timeout)"),
}
END_MARKER = {"goal": "reached", "collision": "collision", "timeout": "timeout"}  # outcome -> marker
DPI = 110  # the resolution of every matplotlib figure the project saves (trajectory pictures, report figures)


def _pil():
    from PIL import Image, ImageDraw  # a core dependency, imported only when something is drawn

    return Image, ImageDraw


def _star(x: float, y: float, r: float) -> list[tuple[float, float]]:
    """The ten corners of a five-pointed star of outer radius ``r`` around ``(x, y)`` (image coordinates)."""
    ang = -np.pi / 2 + np.arange(10) * np.pi / 5
    rad = np.where(np.arange(10) % 2 == 0, r, 0.45 * r)
    return [(float(x + q * np.cos(a)), float(y + q * np.sin(a))) for q, a in zip(rad, ang)]


def draw_marker(d: Any, name: str, x: float, y: float, size: float, color: tuple[int, int, int]) -> None:
    """Draw marker ``name`` of :data:`MARKERS` at image point ``(x, y)``, ``size`` its half-width in pixels."""
    s = size
    if name == "start":
        d.rectangle([x - s * 0.8, y - s * 0.8, x + s * 0.8, y + s * 0.8], fill=color, outline=(0, 0, 0))
    elif name == "goal":
        d.polygon(_star(x, y, s * 1.3), fill=color, outline=(0, 0, 0))
    elif name == "reached":
        d.ellipse([x - s, y - s, x + s, y + s], fill=color, outline=(0, 0, 0), width=2)
    elif name == "collision":
        w = max(2, round(s / 2.5))
        d.line([x - s, y - s, x + s, y + s], fill=(0, 0, 0), width=w + 2)
        d.line([x - s, y + s, x + s, y - s], fill=(0, 0, 0), width=w + 2)
        d.line([x - s, y - s, x + s, y + s], fill=color, width=w)
        d.line([x - s, y + s, x + s, y - s], fill=color, width=w)
    elif name == "timeout":
        d.polygon([(x, y - s), (x + s, y), (x, y + s), (x - s, y)], outline=color, width=2)
    else:
        raise ValueError(f"unknown marker {name!r}; known: {sorted(MARKERS)}")


def _require_reset(env: Any) -> None:
    if getattr(env, "world", None) is None:
        raise RuntimeError("call reset() before rendering: the env has no world yet")


def frame(env: Any, scale: float = 1.0, starts: np.ndarray | None = None,
          outcomes: dict[int, str] | None = None) -> np.ndarray:
    """An ``(H, W, 3)`` uint8 picture of the env's current state (y axis pointing up): obstacles, each
    robot's goal (star) and the robot (filled circle with its heading line and sonar rays). ``starts``
    (``(n, 2)``) adds the start squares; ``outcomes`` (robot index -> outcome) draws each robot whose
    period ended as its end marker (:data:`MARKERS`) instead of the hollow circle of a robot that left."""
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
    mark = max(3.0, 6.0 * scale)
    for i, _ in enumerate(env.possible_agents):
        draw_marker(d, "goal", *pt(*env.goals[i]), mark, _COLORS[i % len(_COLORS)])
    for i, _ in enumerate(env.possible_agents if starts is not None else ()):  # the smaller squares on top
        draw_marker(d, "start", *pt(*starts[i]), mark * 0.7, _COLORS[i % len(_COLORS)])
    for i, _ in enumerate(env.possible_agents):
        col = _COLORS[i % len(_COLORS)]
        x, y = pt(*env.world.positions[i])
        live = bool(env.world.in_space[i])
        if not live and outcomes and outcomes.get(i) in END_MARKER:
            draw_marker(d, END_MARKER[outcomes[i]], x, y, max(mark, r), col)
            continue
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


def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def annotate(img: np.ndarray, title: str, status: str, legend: bool = True) -> np.ndarray:
    """``img`` with a header band (``title`` and a ``status`` line, e.g. the step counter) above it and,
    with ``legend``, a strip below that explains every marker of :data:`MARKERS`."""
    Image, ImageDraw = _pil()
    h, w = img.shape[:2]
    head, foot = 44, 26 if legend else 0
    out = Image.new("RGB", (w, h + head + foot), (255, 255, 255))
    out.paste(Image.fromarray(np.asarray(img, dtype=np.uint8)), (0, head))
    d = ImageDraw.Draw(out)
    d.text((6, 4), title, fill=(0, 0, 0), font=_font(14))
    d.text((6, 23), status, fill=(60, 60, 60), font=_font(13))
    if legend:
        x, y = 8.0, h + head + foot / 2
        font = _font(12)
        for name, (_, text) in MARKERS.items():
            draw_marker(d, name, x + 5, y, 5, (127, 127, 127))
            d.text((x + 14, y - 8), text, fill=(0, 0, 0), font=font)
            x += 24 + d.textlength(text, font=font)
        d.text((x, y - 8), "| colour: robot", fill=(0, 0, 0), font=font)
    return np.asarray(out)


def save_gif(frames: Sequence[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Write ``frames`` (uint8 HxWx3 arrays) as an animated GIF, atomically."""
    Image, _ = _pil()
    if not frames:
        raise ValueError("save_gif needs at least one frame")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.gif")
    # each frame to a palette of its own first (fast octree): the GIF writer's own quantiser takes about
    # three times as long and writes a file three times the size for these flat-coloured pictures
    imgs = [Image.fromarray(np.asarray(f, dtype=np.uint8)).quantize(colors=128, method=Image.Quantize.FASTOCTREE)
            for f in frames]
    imgs[0].save(tmp, save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
    tmp.replace(path)
    return path


def plot_trajectories(obstacles: Sequence[Any], trajectories: np.ndarray, goals: np.ndarray,
                      path: str | Path, world_size: tuple[float, float] = (600.0, 400.0),
                      title: str | None = None, radius: float | None = None,
                      outcomes: Sequence[str | None] | None = None) -> Path:
    """Draw obstacles, each robot's flown path ((T, n, 2) array, NaN-free), its start, its goal and,
    with ``outcomes`` (one per robot, ``swarmpqa.codes.OUTCOMES``), how its period ended, with the
    markers of :data:`MARKERS` and a legend; axes in world units. ``radius`` (the robot radius) draws the
    robot's body at its start.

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
    fig = Figure(figsize=(8.0, 8.0 * h / w + 1.1), layout="constrained")
    ax = fig.subplots()
    for ob in obstacles:
        if ob.vertices is None:
            ax.add_patch(Circle(ob.center, ob.radius, color="0.35"))
        else:
            ax.add_patch(Polygon(np.asarray(ob.vertices), closed=True, color="0.35"))
    used = {"start", "goal"}
    for i in range(traj.shape[1]):
        end = END_MARKER.get(outcomes[i]) if outcomes is not None and i < len(outcomes) else None
        _draw_robot(ax, traj[:, i], goals[i] if i < len(goals) else None, np.array(_COLORS[i % len(_COLORS)]) / 255,
                    radius, end)
        if end:
            used.add(end)
    fig.legend(handles=_legend_handles(used), loc="outside lower center", ncols=len(used) + 1, fontsize=8,
               frameon=False)
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.set_xlabel("x (world units)")
    ax.set_ylabel("y (world units)")
    ax.tick_params(labelsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    tmp.write_bytes(png_bytes(fig, DPI))
    tmp.replace(path)
    return path


def png_bytes(fig: Any, dpi: float) -> bytes:
    """Matplotlib figure ``fig`` as PNG at ``dpi``: the bytes ``fig.savefig(format="png", dpi=dpi)`` writes
    under matplotlib's default ``savefig.*`` settings (face colour, no transparency), from one draw.

    ``savefig`` draws a figure that has a layout engine twice: once to lay it out, then again to render it
    with the layout frozen. An Agg canvas draw lays the figure out (constrained layout runs inside the draw)
    and renders it in one pass at the same dpi, so the file is the same (``tests/test_render.py`` and
    ``tests/test_experiments_plots.py`` compare the bytes) for about a fifth less time a figure."""
    from matplotlib import image
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    canvas.draw()
    buf = io.BytesIO()
    image.imsave(buf, canvas.buffer_rgba(), format="png", origin="upper", dpi=dpi)
    return buf.getvalue()


def _draw_robot(ax: Any, path: np.ndarray, goal: np.ndarray | None, col: np.ndarray, radius: float | None,
                end: str | None) -> None:
    """One robot's flown ``path`` ((T, 2)), its body at the start (with ``radius``), its start and goal
    markers and, for an ``end`` of :data:`END_MARKER`, how its period ended."""
    from matplotlib.patches import Circle

    ax.plot(path[:, 0], path[:, 1], "-", color=col, lw=1.4, zorder=2)
    if radius:
        ax.add_patch(Circle(path[0], radius, fill=False, color=col, lw=0.8, zorder=2))
    ax.plot(*path[0], MARKERS["start"][0], color=col, ms=6, mec="k", mew=0.6, zorder=4)  # over a goal
    if goal is not None:
        ax.plot(*goal, MARKERS["goal"][0], color=col, ms=13, mec="k", mew=0.6, zorder=3)
    if end:
        style = {"reached": {"ms": 8, "mec": "k", "mew": 1.2}, "collision": {"ms": 10, "mec": "k", "mew": 0.8},
                 "timeout": {"ms": 8, "mfc": "none", "mec": col, "mew": 2}}[end]
        ax.plot(*path[-1], MARKERS[end][0], color=col, zorder=4, **style)


def _legend_handles(used: set[str]) -> list[Any]:
    """The legend: the path line, then the markers of :data:`MARKERS` that the figure ``used``."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="0.3", lw=1.4, label="path (colour: robot)")]
    for name, (marker, text) in MARKERS.items():
        if name in used:
            hollow = {"mfc": "none", "mec": "0.3", "mew": 2} if name == "timeout" else {"mec": "k", "mew": 0.6}
            handles.append(Line2D([], [], ls="none", marker=marker, color="0.55", ms=9, label=text, **hollow))
    return handles


def plot_episode(env: Any, path: str | Path, title: str | None = None) -> Path:
    """The trajectory picture of the env's episode so far (``env.trajectory``).

    The env keeps no positions unless built with ``trajectory_steps > 0`` (its last that many steps).
    """
    _require_reset(env)
    if not len(env.trajectory):
        raise ValueError("env.trajectory is empty: build the env with trajectory_steps > 0 to record positions")
    return plot_trajectories(env.world.obstacles, np.asarray(env.trajectory), env.goals, path,
                             (env.config.world.width, env.config.world.height), title, env.config.robot.radius)
