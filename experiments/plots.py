"""Curve and bar figures for the experiment reports (matplotlib, Agg backend, imported lazily).

Every function takes already-aggregated numbers (means with interval bounds), so the tidy CSV tables are
always written before any figure is drawn and a plotting problem can never lose data. Trajectory pictures
and GIFs are drawn by :mod:`swarmpqa.render`.

Readable on its own: every panel has a title, axis labels with units and a legend; each series has its
own line style and marker, so equal series (all zeros) stay distinguishable; an interval is drawn only
where it exists (none from one seed: no zero-width caps); a bar of height 0 keeps a visible outline and
every bar its value; a panel without any finite value says "no data"; figures use matplotlib's
constrained layout, so titles, labels and legends do not overlap.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.files import atomic_write_bytes
from swarmpqa.render import DPI, png_bytes

# {panel title: {category: {series label: (mean, low, high)}}}
Bars = Mapping[str, Mapping[Any, Mapping[str, tuple[float, float, float]]]]


def _pyplot():
    import matplotlib  # a core dependency

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> Path:
    data = png_bytes(fig, DPI)
    _pyplot().close(fig)
    return atomic_write_bytes(path, data)


STYLES = ("-", "--", "-.", ":")
MARKS = ("o", "s", "^", "D", "v", "P", "X", "*")
# reference lines: grey and black dash patterns, apart from the series and from each other
REF_STYLES = (("0.25", (0, (6, 3))), ("0.55", (0, (2, 2))), ("0.1", (0, (8, 2, 2, 2))), ("0.4", (0, (1, 3))))


def _tick(t: float) -> str:
    """An axis tick: ``128``, ``8k`` (thousands from 1,024 on, as the doubling grids run)."""
    if t >= 1000 and float(t / 1024).is_integer():
        return f"{t / 1024:g}k"
    return f"{t:g}"


def _no_data(ax) -> None:
    ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center", color="0.4", fontsize=11)


def _title(fig, title: str | None, cols: int) -> None:
    if title:
        fig.suptitle("\n".join(textwrap.wrap(title, width=60 * cols)), fontsize=11)


def _grid(n: int, size: tuple[float, float] = (5.0, 3.6), cols: int = 3):
    plt = _pyplot()
    cols = max(1, min(n, cols))
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(size[0] * cols, size[1] * rows), squeeze=False,
                             layout="constrained")
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


@dataclass(frozen=True)
class Panel:
    """One axes of a curve figure: ``series`` ``{label: (x, mean, low, high)}``, axis labels, optional
    y-limits, a log2 x-axis (linear between 0 and 1 when a series starts at 0), and labelled horizontal
    reference lines ``((y, label), ...)``."""

    title: str
    series: Mapping[str, tuple[Sequence[float], Sequence[float], Sequence[float], Sequence[float]]]
    xlabel: str
    ylabel: str
    ylim: tuple[float, float] | None = None
    logx: bool = False
    hlines: tuple[tuple[float, str], ...] = ()
    styles: Mapping[str, tuple[Any, ...]] | None = None  # label -> (line style, marker[, colour]); default: by position


def draw_panel(ax, panel: Panel, legend: bool = True) -> None:
    """Draw one curve panel on ``ax``: every series with a finite point, its band, the reference lines (and
    the panel's legend unless ``legend`` is False)."""
    drawn = False
    for j, (label, (x, m, lo, hi)) in enumerate(panel.series.items()):
        x, m, lo, hi = (np.asarray(v, float) for v in (x, m, lo, hi))
        if not (np.isfinite(x) & np.isfinite(m)).any():
            continue
        drawn = True
        ls, mark, *colour = (panel.styles or {}).get(label, (STYLES[j % len(STYLES)], MARKS[j % len(MARKS)]))
        (line,) = ax.plot(x, m, ls=ls, marker=mark, ms=4 if len(x) <= 30 else 0, markevery=max(1, len(x) // 15),
                          lw=1.5, label=str(label), clip_on=False, **({"color": colour[0]} if colour else {}))
        band = np.isfinite(lo) & np.isfinite(hi)
        if band.any():
            ax.fill_between(x[band], lo[band], hi[band], color=line.get_color(), alpha=0.18, lw=0)
    for k, (y, label) in enumerate(panel.hlines):
        if y is not None and np.isfinite(y):
            color, dashes = REF_STYLES[k % len(REF_STYLES)]
            ax.axhline(y, color=color, ls=dashes, lw=1.1, label=label)
    if not drawn:
        _no_data(ax)
    ax.set_title(panel.title, fontsize=10)
    ax.set_xlabel(panel.xlabel)
    ax.set_ylabel(panel.ylabel)
    xs = [float(v) for x, *_ in panel.series.values() for v in x if v is not None and np.isfinite(float(v))]
    if panel.logx:
        ticks = sorted(set(xs))
        if ticks and ticks[0] <= 0:  # a point at 0 (before training): linear up to 1, log2 beyond
            ax.set_xscale("symlog", base=2, linthresh=1.0, linscale=0.5)
            ax.set_xlim(ticks[0] - 0.15, ticks[-1] * 1.15)
        else:
            ax.set_xscale("log", base=2)
        ax.set_xticks(ticks, [_tick(t) for t in ticks])
        ax.minorticks_off()
    elif xs and all(float(v).is_integer() for v in xs):
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if panel.ylim:
        ax.set_ylim(*panel.ylim)
    ax.grid(alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)


def plot_panels(panels: Sequence[Panel], path: str | Path, title: str | None = None, cols: int = 3,
                shared_legend: bool = False) -> Path:
    """Curve panels in a grid of ``cols`` columns; each series its mean line with a shaded interval band.
    ``shared_legend``: one legend for the figure (the series of every panel, by label), under the panels,
    instead of one in each panel (for panels that show the same methods)."""
    fig, axes = _grid(len(panels), cols=cols)
    for ax, panel in zip(axes, panels):
        draw_panel(ax, panel, legend=not shared_legend)
    if shared_legend:
        seen: dict[str, Any] = {}
        for ax in axes:
            for handle, label in zip(*ax.get_legend_handles_labels()):
                seen.setdefault(label, handle)
        if seen:
            fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncol=min(4, len(seen)),
                       fontsize=9)
    _title(fig, title, min(cols, len(panels)))
    return _save(fig, path)


def draw_bars(ax, title: str, cats: Mapping[Any, Mapping[str, tuple[float, float, float]]], ylabel: str,
              points: Mapping[Any, Mapping[str, Sequence[float]]] | None = None, top: float | None = None) -> None:
    """One panel of grouped bars: categories on x, one bar per series within a category, its value written
    above it (inside a tall bar whose axis ends at ``top``; upright when more than four bars share a
    category) and a black error bar where its interval exists;
    ``points`` (per category and series: the per-seed values) are drawn over their bar as small dots; a bar
    of height 0 keeps a visible outline. ``top`` (a rate's 1) ends the axis there, the legend then goes
    below the panel."""
    labels = list(dict.fromkeys(s for c in cats.values() for s in c))
    width = 0.8 / max(len(labels), 1)
    drawn = False
    jitter = np.random.default_rng(0)  # fixed: a figure is a function of its tables
    for j, label in enumerate(labels):
        xs, ms, lows, highs = [], [], [], []
        for i, c in enumerate(cats):
            if label not in cats[c] or not np.isfinite(cats[c][label][0]):
                continue
            m, lo, hi = (float(v) for v in cats[c][label])
            xs.append(i + (j - (len(labels) - 1) / 2) * width)
            ms.append(m)
            lows.append(lo)
            highs.append(hi)
        if not xs:
            continue
        drawn = True
        color = f"C{j % 10}"
        ax.bar(xs, ms, width=width, color=color, edgecolor=color, lw=1.5, label=str(label))
        if points:
            for i, c in enumerate(cats):
                vals = [float(v) for v in (points.get(c, {}).get(label) or ()) if v is not None and np.isfinite(v)]
                if vals:
                    x0 = i + (j - (len(labels) - 1) / 2) * width
                    ax.scatter(x0 + jitter.uniform(-0.25, 0.25, len(vals)) * width, vals, s=6, color="0.1",
                               alpha=0.55, lw=0, zorder=3)
        _bar_values(ax, xs, ms, highs, top, upright=len(labels) > 4)
        ok = np.isfinite(lows) & np.isfinite(highs)
        if ok.any():
            xm, mm = np.asarray(xs)[ok], np.asarray(ms)[ok]
            err = [mm - np.asarray(lows)[ok], np.asarray(highs)[ok] - mm]
            ax.errorbar(xm, mm, yerr=err, fmt="none", ecolor="0.15", elinewidth=1, capsize=3)
    if not drawn:
        _no_data(ax)
    ax.set_xticks(range(len(cats)), [str(c) for c in cats])
    ax.set_title(str(title), fontsize=10)
    ax.set_ylabel("\n".join(textwrap.wrap(ylabel, 40)))
    ax.grid(alpha=0.3, axis="y")
    if drawn and top is not None:  # a rate: the axis ends at its top, the legend goes below the panel
        ax.set_ylim(0.0, top)
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=min(len(labels), 3),
                  frameon=False)
    elif drawn:  # headroom above the tallest bar or error bar, for the values and a one-row legend
        tops = [v for c in cats.values() for m, _, hi in c.values() for v in (m, hi) if np.isfinite(v)]
        high = max(tops) if tops and max(tops) > 0 else 1.0
        ax.set_ylim(min(0.0, min(tops, default=0.0)), 1.35 * high)
        ax.legend(fontsize=8, loc="upper center", ncols=min(len(labels), 4), frameon=False)


def _bar_values(ax, xs: Sequence[float], ms: Sequence[float], highs: Sequence[float], top: float | None,
                upright: bool) -> None:
    """Each bar's value above it and its error bar (inside a bar taller than 3/4 of ``top``), ``upright`` where
    the bars are narrow (a value written across would run into its neighbours')."""
    for x, m, hi in zip(xs, ms, highs):
        inside = top is not None and m > 0.75 * top
        ax.annotate(f"{m:.3g}", (x, m if inside else (max(m, hi) if np.isfinite(hi) else m)),
                    xytext=(0, -3 if inside else 2), textcoords="offset points", ha="center",
                    va="top" if inside else "bottom", fontsize=7, color="white" if inside else "black",
                    rotation=90 if upright else 0)


def plot_bars(panels: Bars, path: str | Path, ylabel: str, title: str | None = None,
              points: Mapping[str, Mapping[Any, Mapping[str, Sequence[float]]]] | None = None,
              top: float | None = None) -> Path:
    """Grouped bars (:func:`draw_bars`), one panel per entry (``points``: per panel, the per-seed values; ``top``:
    where a rate's axis ends); a missing interval (one seed) draws no error bar."""
    fig, axes = _grid(len(panels))
    for ax, (ptitle, cats) in zip(axes, panels.items()):
        draw_bars(ax, ptitle, cats, ylabel, (points or {}).get(ptitle), top)
    _title(fig, title, min(3, len(panels)))
    return _save(fig, path)
