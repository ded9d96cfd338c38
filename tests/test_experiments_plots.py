"""Tests of experiments.plots: curves and bars are written as readable images, without a matplotlib warning;
empty panels say "no data", a one-seed bar has no error bar, a zero bar stays visible, equal series stay
apart."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from experiments import plots

pytestmark = pytest.mark.filterwarnings("error")


def _is_image(path, fmt):
    with Image.open(path) as im:
        return im.format == fmt and im.size[0] > 10


def test_curves_and_bars(tmp_path):
    x = np.arange(5)
    series = {"pqa": (x, x * 1.0, x - 1.0, x + 1.0), "ra": (x, x * 0.5, x * np.nan, x * np.nan)}
    panel = plots.Panel("10%", series, "period", "rate")
    assert _is_image(plots.plot_panels([panel], tmp_path / "c.png", title="t " * 200), "PNG")
    bars = {"steps": {"10%": {"pqa": (3.0, 2.0, 4.0), "ra": (5.0, np.nan, np.nan)},
                      "20%": {"pqa": (4, 3, 5)}}, "empty": {"10%": {"pqa": (np.nan, np.nan, np.nan)}}}
    assert _is_image(plots.plot_bars(bars, tmp_path / "b.png", "steps"), "PNG")


def _ax():
    return Figure(layout="constrained").subplots()


def test_a_panel_without_finite_values_says_no_data():
    ax = _ax()
    nan = [np.nan, np.nan]
    plots.draw_panel(ax, plots.Panel("empty", {"pqa": ([0, 1], nan, nan, nan)}, "period", "rate"))
    assert [t.get_text() for t in ax.texts] == ["no data"] and not ax.lines
    ax = _ax()
    plots.draw_bars(ax, "empty", {"10 %": {"ra": (np.nan, np.nan, np.nan)}}, "rate")
    assert [t.get_text() for t in ax.texts] == ["no data"]


def test_bars_write_their_value_keep_a_zero_bar_visible_and_draw_no_cap_without_an_interval():
    ax = _ax()
    plots.draw_bars(ax, "completion", {"10 %": {"pqa": (0.6, 0.4, 0.8), "ra": (0.0, np.nan, np.nan)}}, "rate")
    zero = [p for p in ax.patches if p.get_height() == 0]
    assert len(zero) == 1 and zero[0].get_linewidth() > 0 and zero[0].get_edgecolor()[3] == 1.0
    assert sorted(t.get_text() for t in ax.texts) == ["0", "0.6"]  # the zero bar is labelled too
    (bars,) = [c for c in ax.containers if c.__class__.__name__ == "ErrorbarContainer"]
    segments = bars.lines[2][0].get_segments()
    assert len(segments) == 1 and np.allclose([s[:, 1] for s in segments], [[0.4, 0.8]])  # pqa only


def test_equal_series_get_their_own_style():
    ax = _ax()
    zero = ([0, 1, 2], [0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3)
    plots.draw_panel(ax, plots.Panel("p", {"pqa": zero, "ra": zero, "apf": zero}, "period", "rate"))
    styles = {(ln.get_linestyle(), ln.get_marker()) for ln in ax.lines}
    assert len(styles) == 3 and ax.get_legend() is not None


@pytest.mark.parametrize("legend", [False, True])
def test_one_draw_writes_the_bytes_savefig_writes(legend):
    """png_bytes draws once; savefig lays out and then draws again: the same file either way, for a grid
    with a suptitle and a figure legend under the panels (constrained layout moves both)."""
    import io

    def figure():
        x = np.array([0.0, 1, 2, 4, 8])
        panels = [plots.Panel(f"panel {i}\nsecond line", {"pqa": (x, x / 8, x / 9, x / 7), "ra": (x, x / 10, x / 11,
                              x / 9)}, "training periods", "rate", (-0.02, 1.02), logx=i % 2 == 0,
                              hlines=((0.5, "target"),)) for i in range(4)]
        fig, axes = plots._grid(len(panels))
        for ax, panel in zip(axes, panels):
            plots.draw_panel(ax, panel, legend=not legend)
        if legend:
            fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3)
        plots._title(fig, "a title long enough to wrap " * 6, 3)
        return fig

    buf = io.BytesIO()
    figure().savefig(buf, format="png", dpi=plots.DPI)
    assert plots.png_bytes(figure(), plots.DPI) == buf.getvalue()
