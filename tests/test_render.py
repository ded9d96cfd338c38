"""Frames, trajectory pictures and GIFs."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import matplotlib
import numpy as np
import pytest
from PIL import Image

from swarmpqa import parallel_env
from swarmpqa import render as rnd
from swarmpqa.world.geometry import circle

matplotlib.use("Agg")


def test_rgb_array_frame():
    env = parallel_env(render_mode="rgb_array", n_agents=4, obstacle_density=0.1)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5
    # obstacles are drawn dark grey, the background is near white
    assert (frame == 90).all(axis=-1).mean() > 0.05
    assert (frame[0, 0] > 240).all()
    env.step({a: 0 for a in env.agents})
    assert not np.array_equal(env.render(), frame)


def test_frame_puts_things_where_they_are(layout_env):
    # one obstacle and two robots at known places; the picture's y axis points up
    env, _ = layout_env([circle(300.0, 300.0, 20.0)], [(100.0, 50.0), (500.0, 200.0)], [(400.0, 80.0)] * 2,
                        [0.0, math.pi])
    frame = rnd.frame(env)
    assert tuple(frame[400 - 300, 300]) == (90, 90, 90)  # obstacle centre
    assert tuple(frame[400 - 300, 300 + 25]) != (90, 90, 90)  # beside it
    assert tuple(frame[400 - 52, 97]) == rnd._COLORS[0]  # inside robot 0, behind its heading line
    assert tuple(frame[400 - 198, 503]) == rnd._COLORS[1]  # robot 1 faces left: behind is +x
    assert tuple(frame[400 - 80, 400]) == rnd._COLORS[1]  # both goals there: robot 1's star drawn last
    half = rnd.frame(env, scale=0.5)
    assert half.shape == (200, 300, 3)


def test_render_mode_none_returns_nothing():
    env = parallel_env(n_agents=2)
    env.reset(seed=0)
    assert env.render() is None


def test_human_mode_shows_and_closes():
    env = parallel_env(render_mode="human", n_agents=2)
    env.reset(seed=0)
    env.step({a: 0 for a in env.agents})  # draws into a matplotlib window (Agg here)
    assert env._viewer is not None
    env.close()
    assert env._viewer is None
    import matplotlib.pyplot as plt

    plt.ioff()  # show() switched interactive mode on; leave pyplot as we found it


def test_plot_episode_writes_a_png(tmp_path):
    env = parallel_env(n_agents=3, obstacle_density=0.1, max_steps=20, trajectory_steps=50)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    while env.agents:
        env.step({a: int(rng.integers(6)) for a in env.agents})
    out = rnd.plot_episode(env, tmp_path / "sub" / "ep.png", title="episode")
    assert out == tmp_path / "sub" / "ep.png" and out.exists()
    with Image.open(out) as img:
        assert img.format == "PNG"
        w, h = img.size
        assert w > 300 and h > 200
        assert len(np.unique(np.asarray(img.convert("RGB")).reshape(-1, 3), axis=0)) > 10
    assert not list(tmp_path.glob("sub/*.tmp.png"))


def test_save_gif_writes_all_frames(tmp_path):
    env = parallel_env(render_mode="rgb_array", n_agents=3, obstacle_density=0.1)
    env.reset(seed=2)
    frames = [env.render()]
    for _ in range(4):
        env.step({a: 0 for a in env.agents})
        frames.append(env.render())
    out = rnd.save_gif(frames, tmp_path / "ep.gif", fps=10)
    with Image.open(out) as img:
        assert img.format == "GIF"
        assert img.n_frames == 5
        assert img.size == (600, 400)
        assert img.info["duration"] == 100
    with pytest.raises(ValueError, match="frame"):
        rnd.save_gif([], tmp_path / "none.gif")


def test_plot_episode_leaves_the_callers_matplotlib_alone(tmp_path):
    """Drawing a file must not switch the pyplot backend nor touch open figures (it used to call use())."""
    script = f"""
import matplotlib, matplotlib.pyplot as plt
fig = plt.figure()
from swarmpqa import parallel_env, render
env = parallel_env(n_agents=2, trajectory_steps=10)
env.reset(seed=0)
render.plot_episode(env, {str(tmp_path / "ep.png")!r})
assert matplotlib.get_backend() == "pdf", matplotlib.get_backend()
assert plt.get_fignums() == [fig.number], plt.get_fignums()
"""
    env = {**os.environ, "MPLBACKEND": "pdf"}
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=120)
    assert (tmp_path / "ep.png").exists()


def test_rendering_before_reset_says_so(tmp_path):
    env = parallel_env(render_mode="rgb_array", n_agents=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.render()
    with pytest.raises(RuntimeError, match="reset"):
        rnd.plot_episode(env, tmp_path / "x.png")


def _ray_drawn(frame, centre, heading, angle) -> bool:
    """Whether the ray colour lies along ``heading + angle`` between the robot's rim and the ray's tip."""
    h = frame.shape[0]
    hits = 0
    for d in (8.0, 11.0, 14.0):
        x, y = np.asarray(centre) + d * np.array([math.cos(heading + angle), math.sin(heading + angle)])
        c, r = int(round(x)), int(round(h - y))
        patch = frame[r - 1:r + 2, c - 1:c + 2].reshape(-1, 3)
        hits += bool((patch == (200, 200, 200)).all(axis=1).any())
    return hits == 3


@pytest.mark.parametrize(("layout", "drawn", "absent"), [
    ("front", (-90, -60, -30, 30, 60, 90), (-150, -45, 45, 150)),
    ("paper", (-150, -90, -45, 45, 90, 150), (-60, -30, 30, 60)),
])
def test_rays_are_drawn_at_their_angles(layout_env, layout, drawn, absent):
    heading = 0.7
    env, _ = layout_env([], [(300.0, 200.0)], [(500.0, 350.0)], [heading], sensor_layout=layout)
    frame = rnd.frame(env)
    for a in drawn:
        assert _ray_drawn(frame, (300.0, 200.0), heading, math.radians(a)), (layout, a)
    for a in absent:
        assert not _ray_drawn(frame, (300.0, 200.0), heading, math.radians(a)), (layout, a)


def _canvas():
    from PIL import Image, ImageDraw

    img = Image.new("RGB", (60, 60), (255, 255, 255))
    return img, ImageDraw.Draw(img)


@pytest.mark.parametrize("name, centre_filled", [("start", True), ("goal", True), ("reached", True),
                                                 ("collision", True), ("timeout", False)])
def test_markers_have_their_own_shapes(name, centre_filled):
    img, d = _canvas()
    rnd.draw_marker(d, name, 30, 30, 8, (200, 0, 0))
    px = np.asarray(img)
    assert (tuple(px[30, 30]) == (200, 0, 0)) == centre_filled  # the hollow diamond of a timeout is empty inside
    assert (px != 255).any(axis=-1).sum() > 20
    assert name in rnd.MARKERS and set(rnd.END_MARKER.values()) <= set(rnd.MARKERS)
    with pytest.raises(ValueError, match="unknown marker"):
        rnd.draw_marker(d, "ring", 30, 30, 8, (0, 0, 0))


def test_frames_mark_starts_and_how_robots_ended(layout_env):
    env, _ = layout_env([], [(100.0, 50.0), (500.0, 200.0)], [(400.0, 80.0), (300.0, 300.0)], [0.0, math.pi])
    starts = np.array([[60.0, 300.0], [200.0, 300.0]])
    env.world.in_space[0] = False  # robot 0 has left the world: drawn as how it ended
    plain = rnd.frame(env, starts=starts)
    ended = rnd.frame(env, starts=starts, outcomes={0: "collision"})
    assert tuple(plain[400 - 300, 60]) == rnd._COLORS[0] and tuple(plain[400 - 300, 200]) == rnd._COLORS[1]
    assert not np.array_equal(plain, ended) and tuple(ended[400 - 50, 100]) in (rnd._COLORS[0], (0, 0, 0))


def test_annotate_adds_a_title_a_counter_and_the_legend():
    img = np.full((100, 600, 3), 250, np.uint8)
    out = rnd.annotate(img, "title", "step 3 of 10 (every step)")
    assert out.shape == (100 + 44 + 26, 600, 3) and np.array_equal(out[44:144], img)
    assert (out[:44] < 100).any() and (out[144:] < 100).any()  # text in the header, markers in the legend
    assert rnd.annotate(img, "t", "s", legend=False).shape == (144, 600, 3)


@pytest.mark.filterwarnings("error")
def test_trajectory_picture_with_outcomes_and_legend(tmp_path):
    traj = np.stack([np.linspace([50.0, 50.0], [300.0, 200.0], 20), np.linspace([500.0, 50.0], [400.0, 300.0], 20)],
                    axis=1)
    out = rnd.plot_trajectories([], traj, np.array([[300.0, 200.0], [100.0, 300.0]]), tmp_path / "t.png",
                                title="two robots", radius=5.0, outcomes=["goal", "timeout"])
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 600


def test_png_bytes_is_what_savefig_writes_in_one_draw():
    """A plain Figure (no pyplot canvas) with constrained layout, an outside legend and a title: the one-draw
    PNG is byte for byte the file savefig writes after its layout draw."""
    import io

    from matplotlib.figure import Figure

    def figure():
        fig = Figure(figsize=(5.0, 4.0), layout="constrained")
        ax = fig.subplots()
        ax.plot([0, 1, 2], [2, 0, 1], label="a path")
        ax.set_title("a title\nover two lines")
        fig.legend(loc="outside lower center", ncols=2)
        return fig

    buf = io.BytesIO()
    figure().savefig(buf, format="png", dpi=110)
    assert rnd.png_bytes(figure(), 110) == buf.getvalue()
