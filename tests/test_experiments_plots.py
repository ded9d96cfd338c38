"""Tests of experiments.plots: curves and bars are written as readable images."""

from __future__ import annotations

import numpy as np
from PIL import Image

from experiments import plots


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
