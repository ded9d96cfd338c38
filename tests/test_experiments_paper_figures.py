"""Tests of experiments.paper.figures: windowed curves with intervals over seeds."""

from __future__ import annotations

import math

from experiments.paper import figures


def test_curves_windows_and_percent():
    periods = [{"strategy": "pqa", "density": 0.1, "seed": s, "period": p, "success": p % 2 == 0, "steps": 10 * p}
               for s in range(3) for p in range(4)]
    panels = figures.curves(periods, "success", window=2)
    x, m, lo, hi = panels["10 % obstacles"]["pqa"]
    assert x == [1.0, 3.0] and m == [50.0, 50.0] and lo == hi == [50.0, 50.0]  # every seed the same
    x, m, lo, hi = figures.curves(periods, "steps", window=4)["10 % obstacles"]["pqa"]
    assert m == [15.0] and not math.isnan(lo[0])
    assert figures.trajectory_figure(None, [])[0] is None
