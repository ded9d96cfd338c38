"""The paper reproduction's figures (Fig. 5-7 analogues), drawn from its tables."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from experiments import plots, stats
from experiments.paper.spec import PaperSpec
from experiments.tables import group_by, nanmean, plural


def _bars(results: list[Mapping], metric: str) -> dict[str, dict[str, tuple[float, float, float]]]:
    out: dict[str, dict[str, tuple[float, float, float]]] = {}
    for r in results:
        out.setdefault(f"{100 * r['density']:g} % obstacles", {})[r["strategy"]] = (
            r[metric], r[f"{metric}_lo"], r[f"{metric}_hi"])
    return out


def curves(periods: list[Mapping], value: str, window: int) -> dict[str, dict[str, tuple]]:
    """Per density panel and strategy: windowed mean of ``value`` per seed, then mean and interval over
    seeds (``success`` in percent)."""
    scale = 100.0 if value == "success" else 1.0
    panels: dict[str, dict[str, tuple]] = {}
    for (strategy, density), grp in group_by(periods, ["strategy", "density"]).items():
        per_seed = group_by(grp, ["seed"])
        n_periods = max(r["period"] for r in grp) + 1
        x, m, lo, hi = [], [], [], []
        for w0 in range(0, n_periods, window):
            vals = [nanmean(float(r[value]) for r in rows if w0 <= r["period"] < w0 + window)
                    for rows in per_seed.values()]
            mean, l_, h_, _ = stats.mean_ci(vals, bounds=(0.0, float("inf")))
            x.append(w0 + min(window, n_periods - w0) / 2)
            m.append(scale * mean)
            lo.append(scale * l_)
            hi.append(scale * h_)
        panels.setdefault(f"{100 * density:g} % obstacles", {})[strategy] = (x, m, lo, hi)
    return panels


def bar_figures(out: Path, results: list[Mapping]) -> dict[str, Path]:
    """Fig. 5 (steps) and Fig. 6 (completion) analogues."""
    title = "mean over seeds; error bars: 95 % t-interval over seeds (none from one seed)"
    return {
        "fig5": plots.plot_bars(
            {"mean steps of completed periods\n(conditional: completed periods only)":
                _bars(results, "steps_completed"),
             "... at the final distance\n(conditional)": _bars(results, "steps_completed_final"),
             "training steps per completed period\n(all steps / completions)":
                _bars(results, "steps_per_completion")},
            out / "fig5_steps.png", "steps", title=f"Fig. 5 analogue: {title}"),
        "fig6": plots.plot_bars(
            {"completion % of training periods": _bars(results, "completion_pct"),
             "... at the final distance": _bars(results, "completion_final_pct")},
            out / "fig6_completion.png", "percent of training periods", title=f"Fig. 6 analogue: {title}"),
    }


def _curve_series(rows: list[Mapping], metric: str, scale: float = 1.0) -> tuple:
    rows = sorted(rows, key=lambda r: r["period"])
    cols = (metric, f"{metric}_lo", f"{metric}_hi")
    return ([r["period"] for r in rows], *([scale * r[c] for r in rows] for c in cols))


def learning_figure(out: Path, curve: list[Mapping], periods: list[Mapping], speed: list[Mapping], n_periods: int,
                    eval_every: int, eval_episodes: int) -> Path:
    """One row per density: greedy success on the held-out periods against training periods (with the
    learning-speed target), greedy steps of the successful ones, and the training completion."""
    window = max(1, n_periods // 10)
    train = curves(periods, "success", window)
    targets = {r["density"]: r["target"] for r in speed}
    panels = []
    for (density,), grp in group_by(curve, ["density"]).items():
        name = f"{100 * density:g} % obstacles"
        by = group_by(grp, ["strategy"])
        target = 100 * targets.get(density, float("nan"))
        hlines = ((target, "target: 80 % of the best plateau"),) if target > 0 else ()
        panels += [
            plots.Panel(f"{name}\ngreedy success, held-out periods",
                        {s: _curve_series(rows, "success", 100.0) for (s,), rows in by.items()}, "training periods",
                        "success %", (-2, 102), hlines=hlines),
            plots.Panel(f"{name}\ngreedy steps (conditional: successful periods)",
                        {s: _curve_series(rows, "steps_completed") for (s,), rows in by.items()}, "training periods",
                        "steps"),
            plots.Panel(f"{name}\ntraining completion (mean over windows of {plural(window, 'period')})",
                        train.get(name, {}),
                        "training period (window centre)", "completion %", (-2, 102)),
        ]
    title = (f"Greedy evaluation every {plural(eval_every, 'training period')} on "
             f"{plural(eval_episodes, 'held-out period')} per start point (left, middle) and completion while "
             "training (right); mean over seeds, band: 95 % t-interval over seeds (none from one seed)")
    return plots.plot_panels(panels, out / "learning_curves.png", title=title)


def _recorded(record: Mapping) -> Mapping:
    """The evaluation row whose path a run recorded: the first episode of its last evaluation."""
    evals = record["result"]["tables"]["eval"]
    last = max(r["period"] for r in evals)
    return next(r for r in evals if r["period"] == last and r["episode"] == 0)


def trajectory_figure(out: Path, records: list[Mapping]) -> tuple[Path | None, str]:
    """Fig. 7: the greedy PQA path at the lowest density; the first run (seed, start point order) whose
    greedy path reached the goal, else the first run. Returns the picture and a sentence saying which."""
    from swarmpqa import render

    cands = [r for r in records if PaperSpec(**r["spec"]).arm == "pqa"]
    if not cands:
        return None, "no PQA run, so no Fig. 7."
    d = min(r["spec"]["density"] for r in cands)
    cands = sorted((r for r in cands if r["spec"]["density"] == d),
                   key=lambda r: (r["spec"]["seed"], r["spec"]["start_point"]))
    ok = [r for r in cands if _recorded(r)["success"]]
    pick = ok[0] if ok else cands[0]
    ev = _recorded(pick)
    obstacles = [SimpleNamespace(**o) for o in pick["result"]["map"]]
    spec = pick["spec"]
    title = (f"greedy PQA path, {100 * d:g} % obstacles, seed {spec['seed']}, start point "
             f"{spec['start_point']}: {ev['outcome']} after {ev['steps']} steps")
    path = render.plot_trajectories(obstacles, np.asarray(pick["result"]["path"], float),
                                    np.asarray([pick["result"]["goal"]]), out / "fig7_trajectory.png",
                                    title=title, radius=5.0, outcomes=[ev["outcome"]])
    how = (f"Fig. 7 shows the first of the {len(cands)} PQA runs at {100 * d:g} % (in seed, start-point "
           f"order) whose greedy path reached its goal; {len(ok)} of {len(cands)} did." if ok else
           f"none of the {len(cands)} greedy PQA paths at {100 * d:g} % reached its goal; Fig. 7 shows the first "
           "one as it is.")
    return path, how


CAPTIONS = {
    "fig5": "Fig. 5 analogue: mean steps of the completed training periods (conditional on completing), the same at "
            "the final distance, and all training steps per completed period; bars: means over seeds, the number "
            "on a bar its mean; error bars: 95 % t-interval over seeds (none from one seed)",
    "fig6": "Fig. 6 analogue: percent of training periods completed, overall and at the final distance; bars and "
            "error bars as in Fig. 5",
    "learning": "greedy success and greedy steps (conditional on success) on the held-out periods against training "
                "periods, beside the completion while training (means over windows of periods, window stated in "
                "each panel); means over seeds, bands: 95 % t-interval over seeds; dashed line: the "
                "learning-speed target",
    "fig7": "Fig. 7: the greedy PQA path of one start point: square = start, star = goal, filled circle with a black "
            "rim = reached its goal, cross = collision, hollow diamond = step limit",
}


def captions(figs: dict[str, Path]) -> list[tuple[Path, str]]:
    """Each figure of ``figs`` with the caption ``report.html`` prints under it."""
    return [(path, CAPTIONS.get(key, key)) for key, path in figs.items()]
