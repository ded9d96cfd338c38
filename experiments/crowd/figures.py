"""The crowd study's figures, drawn from its statistics tables (never from raw runs), and the trajectory
picture and GIF of one recorded evaluation episode, replayed through the env from its recorded actions."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from experiments import plots
from experiments.crowd.metrics import METRICS, SETTING, panel_name, robots
from experiments.crowd.spec import CrowdSpec, eval_schedule, make_env
from experiments.tables import group_by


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
    by_setting = group_by(curve, list(SETTING))
    train_by = group_by(train_curves, list(SETTING))
    targets = {tuple(r[k] for k in SETTING): r["target"] for r in speed}
    for setting, grp in list(by_setting.items())[:MAX_LEARNING_ROWS]:
        name = panel_name(setting)
        comp, steps, fixed = {}, {}, []
        for (method,), rows in group_by(sorted(grp, key=lambda r: r["period"]), ["method"]).items():
            if len(rows) == 1:
                fixed.append((rows[0]["completion"], f"{method} (no training)"))
                continue
            comp[method] = _series(rows, "period", "completion")
            steps[method] = _series(rows, "period", "steps_to_goal")
        target = targets.get(setting, float("nan"))
        hlines = (*fixed, *([(target, "target: 80 % of the best plateau")] if target > 0 else []))
        train = {m: _series(rows, "period", "completion") for (m,), rows in
                 group_by(train_by.get(setting, []), ["method"]).items()}
        window = train_by[setting][0]["window"] if train_by.get(setting) else 1
        panels += [
            plots.Panel(f"{name}\ngreedy completion, held-out tasks", comp, "training periods", "completion rate",
                        (-0.02, 1.02), hlines=hlines),
            plots.Panel(f"{name}\ngreedy steps to goal", steps, "training periods", "steps (arrived robots)"),
            plots.Panel(f"{name}\ntraining completion", train, "training period",
                        f"completion rate (windows of {window})", (-0.02, 1.02)),
        ]
    title = (f"Greedy evaluation {eval_schedule(eval_every)} on {eval_episodes} held-out tasks; mean over "
             "seeds with a 95 % bootstrap band")
    return plots.plot_panels(panels, out / "learning_curves.png", title=title)


def experience_figure(out: Path, curve: list[Mapping]) -> Path | None:
    """Greedy completion on the held-out tasks against the agent-steps and against the wall-clock seconds
    of training before each evaluation (means over seeds), one row per setting (the first
    :data:`MAX_LEARNING_ROWS`): every learning method, tabular and deep, at equal experience and at equal
    time. ``None`` when no method has two evaluation points."""
    rows_out = []
    for setting, grp in list(group_by(curve, list(SETTING)).items())[:MAX_LEARNING_ROWS]:
        steps, secs = {}, {}
        for (method,), rows in group_by(sorted(grp, key=lambda r: r["point"]), ["method"]).items():
            if len(rows) > 1:
                x, *ys = _series(rows, "agent_steps", "completion")
                steps[method] = ([v / 1000 for v in x], *ys)
                secs[method] = _series(rows, "train_seconds", "completion")
        if steps:
            name = panel_name(setting)
            rows_out += [plots.Panel(f"{name}\ngreedy completion at equal experience", steps,
                                     "thousand agent-steps of training (live robots)", "completion rate",
                                     (-0.02, 1.02)),
                         plots.Panel(f"{name}\ngreedy completion at equal time", secs,
                                     "wall-clock seconds of training", "completion rate", (-0.02, 1.02))]
    if not rows_out:
        return None
    title = ("Greedy completion on the held-out tasks against the training experience and time before each "
             "evaluation; mean over seeds with a 95 % bootstrap band")
    return plots.plot_panels(rows_out, out / "learning_experience.png", title=title, cols=2)


def final_bars(out: Path, results: list[Mapping]) -> dict[str, Path]:
    """One bar figure per headline metric, at 8 robots (or the largest count run)."""
    counts = sorted({r["n_agents"] for r in results})
    n_show = 8 if 8 in counts else counts[-1]
    figs = {}
    for metric in ("completion", "contacts_robot", "team_success", "steps_to_goal"):
        bars: dict[str, dict[str, dict[str, tuple]]] = {}
        for r in results:
            if r["n_agents"] == n_show:
                bars.setdefault(f"{r['scenario']}, {robots(n_show)}", {}).setdefault(
                    f"{100 * r['density']:g} %", {})[r["method"]] = (r[metric], r[f"{metric}_lo"], r[f"{metric}_hi"])
        figs[f"final_{metric}"] = plots.plot_bars(bars, out / f"final_{metric}.png", METRICS[metric][0],
                                                  title=f"{METRICS[metric][0]} (greedy evaluation, 95 % "
                                                        "bootstrap interval over seeds)")
    return figs


def congestion_figures(out: Path, results: list[Mapping]) -> dict[str, Path]:
    """Metrics against the robot count, one panel per (scenario, density); only for a sweep."""
    if len({r["n_agents"] for r in results}) < 2:
        return {}
    figs = {}
    for metric in ("completion", "contacts_robot", "min_separation", "met_rate", "team_success"):
        panels: dict[str, dict[str, tuple]] = {}
        for key, grp in group_by(results, ["method", "scenario", "density"]).items():
            grp = sorted(grp, key=lambda r: r["n_agents"])
            panels.setdefault(f"{key[1]}, {100 * key[2]:g} % obstacles", {})[key[0]] = _series(grp, "n_agents",
                                                                                              metric)
        figs[f"congestion_{metric}"] = plots.plot_curves(panels, out / f"congestion_{metric}.png",
                                                         "robots in the world", METRICS[metric][0], logx=True)
    return figs


def replay_figures(out: Path, records: list[Mapping], make_gif: bool) -> tuple[dict[str, Path], str]:
    """Trajectory picture (and GIF) of the first recorded evaluation episode, PQA preferred; returns the
    files and a sentence saying which episode it is and whether the replay matched the record."""
    from swarmpqa import render

    recs = [r for r in records if r["result"].get("replay")]
    if not recs:
        return {}, "No evaluation episode was recorded."
    rec = ([r for r in recs if r["spec"]["strategy"] == "pqa"] or recs)[0]
    spec = CrowdSpec(**rec["spec"])
    rp = rec["result"]["replay"]
    positions = np.asarray(rp["positions"], float)
    env = make_env(spec, render_mode="rgb_array" if make_gif else None)
    env.reset(seed=rp["map_seed"])
    env.reset(seed=rp["eval_seed"], options={"keep_map": True})
    stride = max(1, math.ceil(len(rp["actions"]) / 150))
    frames = [env.render()] if make_gif else []
    worst = float(np.max(np.abs(env.positions - positions[0])))
    for t, row in enumerate(rp["actions"]):
        env.step({a: int(row[i]) for i, a in enumerate(env.possible_agents) if a in env.agents})
        worst = max(worst, float(np.max(np.abs(env.positions - positions[t + 1]))))
        if make_gif and (t % stride == 0 or t == len(rp["actions"]) - 1):
            frames.append(env.render())
    where = panel_name((spec.scenario, spec.density, spec.n_agents))
    figs = {"trajectory": render.plot_trajectories(
        env.world.obstacles, positions, np.asarray(rp["goals"]), out / "trajectory.png",
        (env.config.world.width, env.config.world.height), f"{spec.method}, {where}, greedy evaluation",
        env.config.robot.radius)}
    if make_gif:
        figs["gif"] = render.save_gif(frames, out / "episode.gif", fps=15)
    match = ("the replay through the env matched the recorded positions exactly" if worst < 0.01 else
             f"the replay through the env drifted from the recorded positions by up to {worst:.2f} units")
    return figs, (f"`trajectory.png`{' and `episode.gif`' if make_gif else ''} show the first evaluation "
                  f"episode of {spec.method}, {where}, seed {spec.seed}; {match}.")
