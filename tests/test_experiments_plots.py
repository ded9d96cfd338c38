"""Tests of experiments.plots: every figure kind is written as a readable image."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from experiments import plots


@dataclass(frozen=True)
class _Ob:
    kind: str
    center: tuple
    radius: float
    vertices: object


def _is_image(path, fmt):
    with Image.open(path) as im:
        return im.format == fmt and im.size[0] > 10


def test_curves_and_bars(tmp_path):
    x = np.arange(5)
    curves = {"10%": {"pqa": (x, x * 1.0, x - 1.0, x + 1.0), "ra": (x, x * 0.5, x * np.nan, x * np.nan)}}
    assert _is_image(plots.plot_curves(curves, tmp_path / "c.png", "period", "rate"), "PNG")
    bars = {"steps": {"10%": {"pqa": (3.0, 2.0, 4.0), "ra": (5.0, np.nan, np.nan)},
                      "20%": {"pqa": (4, 3, 5)}}}
    assert _is_image(plots.plot_bars(bars, tmp_path / "b.png", "steps"), "PNG")


def test_trajectories_and_gif(tmp_path):
    obs = [_Ob("circle", (100.0, 100.0), 20.0, None),
           _Ob("rect", (300.0, 200.0), 20.0, np.array([[280, 180], [320, 180], [320, 220], [280, 220.0]]))]
    trajs = np.array([[[10.0, 10], [500.0, 300]], [[50, 60], [400, 250]], [[90, 90], [400, 250]]])
    goals = np.array([[100.0, 150], [350, 250]])
    assert _is_image(plots.plot_trajectories(obs, trajs, goals, tmp_path / "t.png"), "PNG")
    frames = [np.full((20, 30, 3), i * 40, np.uint8) for i in range(4)]
    assert _is_image(plots.save_gif(frames, tmp_path / "a.gif"), "GIF")
