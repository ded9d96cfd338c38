"""The crowd study's figures, drawn from its statistics tables (never from raw runs), and the trajectory
picture and GIF of one recorded evaluation episode, replayed through the env from its recorded actions."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from experiments import plots
from experiments.crowd.metrics import METRICS, SETTING, bounds, panel_name, robots, shown
from experiments.crowd.spec import CrowdSpec, eval_schedule, make_env
from experiments.tables import group_by, plural


def _series(rows: list[Mapping], x: str, metric: str) -> tuple:
    return tuple([r[c] for r in rows] for c in (x, metric, f"{metric}_lo", f"{metric}_hi"))


MAX_LEARNING_ROWS = 6


def learning_figure(out: Path, curve: list[Mapping], train_curves: list[Mapping], speed: list[Mapping],
                    eval_every: int, eval_episodes: int) -> Path | None:
    """One row per setting (the first :data:`MAX_LEARNING_ROWS`): greedy completion on the held-out tasks
    against training periods (with the learning-speed target), greedy steps to goal, and the training
    completion; methods without training are drawn as flat reference lines."""
    if not curve:
        return None
    panels = []
    doubling = eval_every == 0  # evaluations after 0, 1, 2, 4, ...: a log2 axis spaces them evenly
    periods_axis = "training periods (log2 scale above 1)" if doubling else "training periods"
    by_setting = group_by(curve, list(SETTING))
    train_by = group_by(train_curves, list(SETTING))
    targets = {tuple(r[k] for k in SETTING): r["target"] for r in speed}
    for setting, grp in list(by_setting.items())[:MAX_LEARNING_ROWS]:
        name = panel_name(setting)
        comp, steps, fixed = {}, {}, []
        for (method,), rows in group_by(sorted(grp, key=lambda r: r["period"]), ["method"]).items():
            if len(rows) == 1:
                fixed.append((rows[0]["completion"], f"{shown(method)} (no training)"))
                continue
            comp[shown(method)] = _series(rows, "period", "completion")
            steps[shown(method)] = _series(rows, "period", "steps_charged")
        target = targets.get(setting, float("nan"))
        hlines = (*fixed, *([(target, "target: 80 % of the best plateau")] if target > 0 else []))
        train = {shown(m): _series(rows, "period", "completion") for (m,), rows in
                 group_by(train_by.get(setting, []), ["method"]).items()}
        window = train_by[setting][0]["window"] if train_by.get(setting) else 1
        panels += [
            plots.Panel(f"{name}\ngreedy completion, held-out tasks", comp, periods_axis, "completion rate",
                        (-0.02, 1.02), logx=doubling, hlines=hlines),
            plots.Panel(f"{name}\ngreedy steps, non-arrivals at the step limit", steps, periods_axis,
                        "steps per robot", logx=doubling),
            plots.Panel(f"{name}\ntraining completion (mean over windows of {plural(window, 'period')})", train,
                        "training period (window centre)", "completion rate", (-0.02, 1.02)),
        ]
    title = (f"Greedy evaluation {eval_schedule(eval_every)} on {plural(eval_episodes, 'held-out task')} (left, "
             "middle) and completion while training (right); mean over seeds, band: 95 % t-interval over "
             "seeds (none from one seed)")
    return plots.plot_panels(panels, out / "learning_curves.png", title=title)


def experience_figure(out: Path, curve: list[Mapping]) -> Path | None:
    """Greedy completion on the held-out tasks against the agent-steps and against the wall-clock seconds
    of training before each evaluation (means over seeds), one row per setting (the first
    :data:`MAX_LEARNING_ROWS`): every learning method, tabular and deep, at equal experience and at equal
    time. ``None`` when no method has two evaluation points."""
    rows_out = []
    styles = method_looks(curve)
    for setting, grp in list(group_by(curve, list(SETTING)).items())[:MAX_LEARNING_ROWS]:
        steps, secs = {}, {}
        for method, rows in _curves_in_order(grp):
            if len(rows) > 1:
                x, *ys = _series(rows, "agent_steps", "completion")
                steps[shown(method)] = ([v / 1000 for v in x], *ys)
                secs[shown(method)] = _series(rows, "train_seconds", "completion")
        if steps:
            name = panel_name(setting)
            rows_out += [plots.Panel(f"{name}\ngreedy completion at equal experience", steps,
                                     "thousand agent-steps of training (live robots)", "completion rate",
                                     (-0.02, 1.02), styles=styles),
                         plots.Panel(f"{name}\ngreedy completion at equal time", secs,
                                     "wall-clock seconds of training", "completion rate", (-0.02, 1.02),
                                     styles=styles)]
    if not rows_out:
        return None
    title = ("Greedy completion on the held-out tasks against the training experience and time before each "
             "evaluation; mean over seeds, band: 95 % t-interval over seeds (none from one seed)")
    return plots.plot_panels(rows_out, out / "learning_experience.png", title=title, cols=2, shared_legend=True)


STRATEGY_LOOK = {"pqa": ("o", "C0"), "ra": ("s", "C1"), "pqa_all": ("^", "C2"), "boltzmann": ("D", "C3"),
                 "epsilon_greedy": ("v", "C4"), "greedy": ("P", "C5"), "pqa_fixed": ("X", "C6"),
                 "ra_fixed": ("*", "C7")}


def method_style(method: str, j: int) -> tuple[Any, str, str]:
    """Line style, marker and colour of a method, the same in every panel: one marker and colour per
    strategy; the competent learner solid, the learner as published dashed, other variants dash-dotted."""
    base, _, rest = method.partition("[")
    ls = "--" if rest.startswith("paper") else "-." if rest or "+" in base else "-"
    strategy = base.split(":")[-1].split("+")[0]
    mark, colour = STRATEGY_LOOK.get(strategy, (plots.MARKS[j % len(plots.MARKS)], f"C{8 + j % 2}"))
    return ls, mark, colour


def method_looks(rows: list[Mapping]) -> dict[str, tuple[Any, str, str]]:
    """Each method of ``rows`` (by its shown name) and its :func:`method_style`, numbered in legend order over
    all of them: one look per method in every panel of a figure, whichever methods a panel has."""
    methods = sorted({r["method"] for r in rows}, key=_order)
    return {shown(m): method_style(m, j) for j, m in enumerate(methods)}


def steps_figure(out: Path, curve: list[Mapping], per_point: str, budget: int) -> Path | None:
    """The key figure: greedy completion on the held-out tasks against training agent-steps (log2 axis, at
    the points of the budget's grid), one panel per setting, every learning method a line (band: 95 %
    t-interval over seeds), every method without training a labelled horizontal line."""
    from experiments.crowd.spec import eval_steps

    grid = eval_steps(budget)
    panels = []
    styles = method_looks(curve)
    for setting, grp in group_by(curve, list(SETTING)).items():  # curve rows come in the study's setting order
        series, fixed = {}, []
        for method, rows in _curves_in_order(grp):
            if len(rows) == 1:
                fixed.append((rows[0]["completion"], f"{shown(method)} (no training)"))
                continue
            series[shown(method)] = ([grid[r["point"]] for r in rows],
                                     *([r[c] for r in rows] for c in ("completion", "completion_lo", "completion_hi")))
        panels.append(plots.Panel(panel_name(setting), series, "training agent-steps (log2 scale)",
                                  "greedy completion", (0.0, 1.0), logx=True, hlines=tuple(fixed), styles=styles))
    if not panels:
        return None
    title = ("Greedy completion on the held-out tasks against training agent-steps, per setting: mean over seeds, "
             f"band: 95 % t-interval over seeds; {per_point}; "
             "solid: the competent learner, dashed: the learner as published; grey lines: methods without training")
    return plots.plot_panels(panels, out / "learning_curves.png", title=title, cols=4, shared_legend=True)


def _curves_in_order(grp: list[Mapping]) -> list[tuple[str, list[Mapping]]]:
    """Each method of one setting's curve rows with its rows by evaluation point, methods in legend order."""
    by_method = group_by(sorted(grp, key=lambda r: r["point"]), ["method"])
    return sorted(((method, rows) for (method,), rows in by_method.items()), key=lambda mr: _order(mr[0]))


def _order(method: str) -> tuple:
    """Legend order: the competent learner's strategies, then the published learner's, then the rest."""
    base, _, rest = method.partition("[")
    strategy = base.split(":")[-1].split("+")[0]
    look = list(STRATEGY_LOOK)
    return (bool(rest), look.index(strategy) if strategy in look else len(look), method)


FINAL_BARS = ("completion", "contacts_robot", "team_success", "steps_to_goal", "steps_charged")


def final_bars(out: Path, results: list[Mapping], seeds: list[Mapping] = ()) -> dict[str, Path]:
    """One bar figure per headline metric, at 8 robots (or the largest count run), each seed's value a dot
    over its bar (``seeds``: the per-seed rows), rates on an axis that ends at 1."""
    counts = sorted({r["n_agents"] for r in results})
    n_show = 8 if 8 in counts else counts[-1]
    figs = {}
    for metric in FINAL_BARS:
        bars: dict[str, dict[str, dict[str, tuple]]] = {}
        points: dict[str, dict[str, dict[str, list]]] = {}
        for r in results:
            if r["n_agents"] == n_show:
                panel, cat = f"{r['scenario']}, {robots(n_show)}", f"{100 * r['density']:g} % obstacles"
                bars.setdefault(panel, {}).setdefault(cat, {})[shown(r["method"])] = (
                    r[metric], r[f"{metric}_lo"], r[f"{metric}_hi"])
        for r in seeds:
            if r["n_agents"] == n_show:
                panel, cat = f"{r['scenario']}, {robots(n_show)}", f"{100 * r['density']:g} % obstacles"
                points.setdefault(panel, {}).setdefault(cat, {}).setdefault(shown(r["method"]), []).append(r[metric])
        figs[f"final_{metric}"] = plots.plot_bars(
            bars, out / f"final_{metric}.png", METRICS[metric][0],
            title=f"{METRICS[metric][0]}: last greedy evaluation, mean over seeds (dots: the seeds); error bars: "
                  "95 % t-interval over seeds (none from one seed)", points=points,
            top=1.0 if bounds(metric) == (0.0, 1.0) else None)
    return figs


def congestion_figures(out: Path, results: list[Mapping]) -> dict[str, Path]:
    """Metrics against the robot count, one panel per (scenario, density); only for a sweep."""
    if len({r["n_agents"] for r in results}) < 2:
        return {}
    figs = {}
    styles = method_looks(results)
    for metric in ("completion", "contacts_robot", "min_separation", "met_rate", "team_success"):
        series: dict[str, dict[str, tuple]] = {}
        for key, grp in group_by(sorted(results, key=lambda r: _order(r["method"])),
                                 ["method", "scenario", "density"]).items():
            grp = sorted(grp, key=lambda r: r["n_agents"])
            series.setdefault(f"{key[1]}, {100 * key[2]:g} % obstacles", {})[shown(key[0])] = _series(
                grp, "n_agents", metric)
        panels = [plots.Panel(name, s, "robots in the world (log scale)", METRICS[metric][0], logx=True,
                              styles=styles) for name, s in series.items()]
        figs[f"congestion_{metric}"] = plots.plot_panels(
            panels, out / f"congestion_{metric}.png",
            title=f"{METRICS[metric][0]} against the robot count: mean over seeds, band: 95 % t-interval "
                  "over seeds", shared_legend=True)
    return figs


MAX_GIF_FRAMES = 400  # every step of an episode up to this many steps; a stated stride beyond


def replay_figures(out: Path, records: list[Mapping], make_gif: bool) -> tuple[dict[str, Path], str]:
    """Trajectory picture (and GIF) of a recorded evaluation episode (PQA preferred, then 8 robots or the
    most robots run, then the first recorded), both with the markers of :data:`swarmpqa.render.MARKERS`
    (start, goal, and how each robot's period ended); the GIF has a title, a step counter and every step
    (or every ``k``-th, stated in it, for episodes longer than :data:`MAX_GIF_FRAMES`). Returns the files
    and a sentence saying which episode it is, the frame stride, and whether the replay matched the
    record."""
    from swarmpqa import render

    recs = [r for r in records if r["result"].get("replay")]
    if not recs:
        return {}, "No evaluation episode was recorded."
    recs = [r for r in recs if r["spec"]["strategy"] == "pqa"] or recs
    rec = max(recs, key=lambda r: (r["spec"]["n_agents"] == 8, r["spec"]["n_agents"], -recs.index(r)))
    spec = CrowdSpec(**rec["spec"])
    rp = rec["result"]["replay"]
    positions = np.asarray(rp["positions"], float)
    env = make_env(spec, render_mode="rgb_array" if make_gif else None)
    env.reset(seed=rp["map_seed"])
    env.reset(seed=rp["eval_seed"], options={"keep_map": True})
    starts = env.positions.copy()
    total = len(rp["actions"])
    stride = max(1, math.ceil(total / MAX_GIF_FRAMES))
    where = panel_name((spec.scenario, spec.density, spec.n_agents))
    title = f"{shown(spec.method)}, {where}, seed {spec.seed}: greedy evaluation episode"
    every = "every step" if stride == 1 else f"every {stride}th step shown"
    outcomes: dict[int, str] = {}
    index = {a: i for i, a in enumerate(env.possible_agents)}

    def picture(t: int) -> np.ndarray:
        img = render.frame(env, starts=starts, outcomes=outcomes)
        return render.annotate(img, title, f"step {t} of {total} ({every}); {_ended(outcomes) or 'all flying'}")

    frames = [picture(0)] if make_gif else []
    worst = float(np.max(np.abs(env.positions - positions[0])))
    for t, row in enumerate(rp["actions"]):
        _, _, _, _, infos = env.step({a: int(row[i]) for i, a in enumerate(env.possible_agents) if a in env.agents})
        outcomes.update({index[a]: info["outcome"] for a, info in infos.items() if info.get("outcome")})
        worst = max(worst, float(np.max(np.abs(env.positions - positions[t + 1]))))
        if make_gif and ((t + 1) % stride == 0 or t == total - 1):
            frames.append(picture(t + 1))
    figs = {"trajectory": render.plot_trajectories(
        env.world.obstacles, positions, np.asarray(rp["goals"]), out / "trajectory.png",
        (env.config.world.width, env.config.world.height), title, env.config.robot.radius,
        outcomes=[outcomes.get(i) for i in range(len(env.possible_agents))])}
    if make_gif:
        figs["gif"] = render.save_gif(frames, out / "episode.gif", fps=15)
    match = ("the replay through the env matched the recorded positions exactly" if worst < 0.01 else
             f"the replay through the env drifted from the recorded positions by up to {worst:.2f} units")
    ended = _ended(outcomes) or "none ended"
    gif = f" and `episode.gif` ({len(frames)} frames, {every}, 15 frames/s)" if make_gif else ""
    return figs, (f"`trajectory.png`{gif} show the first evaluation episode of {shown(spec.method)}, {where}, seed "
                  f"{spec.seed} ({total} steps; robots: {ended}); {match}.")


ENDED = {"goal": "reached the goal", "collision": "collided", "timeout": "timed out"}


def _ended(outcomes: Mapping[int, str]) -> str:
    """``"5 reached the goal, 1 collided"``: how many robots ended each way so far (empty when none)."""
    counts = {o: sum(v == o for v in outcomes.values()) for o in ENDED}
    return ", ".join(f"{n} {ENDED[o]}" for o, n in counts.items() if n)


def captions(figs: Mapping[str, Path]) -> list[tuple[Path, str]]:
    """Each figure of ``figs`` with the caption ``report.html`` prints under it (what it shows, how it
    aggregates, what its marks mean), in the order of ``figs``."""
    band = "means over seeds; bands and error bars: 95 % t-interval over seeds (none from one seed)"
    fixed = {
        "learning": "greedy completion and greedy steps (the step limit charged to every robot that did not arrive) "
                    "on the held-out tasks against training periods, beside the completion rate while training "
                    f"(means over windows of periods, window stated in each panel); {band}; dashed lines: methods "
                    "without training and the learning-speed target",
        "steps": "greedy completion on the held-out tasks against the training agent-steps before each evaluation "
                 "(log2 axis), one panel per setting; means over seeds, bands: 95 % t-interval over seeds; solid "
                 "lines: the competent learner (o PQA, s RA, ^ PQA in every behaviour), dashed: the learner as "
                 "published; grey dashed horizontal lines: methods without training (APF, the prior alone)",
        "experience": f"greedy completion against the agent-steps and the seconds of training before each evaluation; "
                      f"{band}",
        "trajectory": "the paths of one greedy evaluation episode, one colour per robot: square = start, star = goal, "
                      "filled circle with a black rim = reached its goal, cross = collision, hollow diamond = step "
                      "limit",
        "gif": "the same episode step by step, with the same markers; the header counts the steps and the robots "
               "that ended so far",
    }
    out = []
    for key, path in figs.items():
        if key in fixed:
            text = fixed[key]
        elif key.startswith("final_"):
            text = f"{METRICS[key[len('final_'):]][0]} at the last greedy evaluation; bars: {band}; the number on a " \
                   "bar is its mean"
        elif key.startswith("congestion_"):
            text = f"{METRICS[key[len('congestion_'):]][0]} against the number of robots in the world; {band}"
        else:
            text = key
        out.append((path, text))
    return out
