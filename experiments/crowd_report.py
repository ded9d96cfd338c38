"""Tables, figures, GIF and the written summary of ``python -m experiments.crowd``.

Order of work: tidy tables first (``robots.csv``: every robot of every episode, train and eval;
``teams.csv``: every episode; ``per_seed.csv``; ``results.csv``; ``curves.csv``; ``tests.csv``), then the
PNG figures, the trajectory picture and GIF of one evaluation episode, then ``summary.md``, whose every
sentence is computed from those tables.

Final metrics come from the greedy evaluation episodes, reduced to one number per seed (the unit of the
95 % CIs and of the paired tests, since every method meets the same maps and tasks):
``completion`` (robots reaching their goal), ``steps_to_goal`` (mean steps of the robots that arrived),
``contacts_obstacle``/``contacts_wall``/``contacts_robot`` (per robot and episode), ``timeout_rate``,
``path_efficiency`` (A* shortest path on the map / path flown, arrivals only), ``min_separation`` (closest
rim-to-rim gap to another robot), ``team_success`` (all robots of an episode arrived) and ``makespan``
(steps until the last robot arrived, episodes with team success); beside them ``train_completion``, the
completion rate over all training periods (selection strategy and learning on).
"""

from __future__ import annotations

import math
from argparse import Namespace
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from experiments import plots, report
from experiments.runner import atomic_write_csv, atomic_write_text, collect_tables, spec_dict

SPEC_COLUMNS = ("policy", "strategy", "scenario", "density", "n_agents", "seed")
SETTING = ("scenario", "density", "n_agents")
METRICS = {
    "completion": ("completion rate", "higher"),
    "steps_to_goal": ("steps to goal", "lower"),
    "contacts_obstacle": ("obstacle contacts / robot", "lower"),
    "contacts_wall": ("wall contacts / robot", "lower"),
    "contacts_robot": ("robot contacts / robot", "lower"),
    "timeout_rate": ("timeout rate", "lower"),
    "path_efficiency": ("path efficiency", "higher"),
    "min_separation": ("min separation", "higher"),
    "team_success": ("team success", "higher"),
    "makespan": ("makespan", "lower"),
    "train_completion": ("completion rate during training", "higher"),
}
TESTED = (
    "train_completion",
    "completion",
    "steps_to_goal",
    "contacts_robot",
    "contacts_obstacle",
    "team_success",
    "path_efficiency",
)


def write_run_config(out: Path, args: Namespace, specs: Sequence[Any]) -> Path:
    """``config.json``: arguments, the env config of every setting, every run's spec and seeds."""
    from experiments.crowd import make_env, run_seeds

    envs = {}
    for s in specs:
        key = f"{s.scenario}/d{s.density:g}/n{s.n_agents}"
        if key not in envs:
            envs[key] = make_env(s).config.to_dict()
    runs = [
        {"spec": spec_dict(s), "seeds": {k: v for k, v in run_seeds(s).items() if k in ("map", "learner")}}
        for s in specs
    ]
    return report.write_config(out, "crowd", vars(args), env_config=envs, runs=runs)


# ---------------------------------------------------------------------------------------- reductions
def _method(row: Mapping[str, Any]) -> str:
    return row["policy"] if row["strategy"] == "-" else f"{row['policy']}:{row['strategy']}"


def _finite_mean(values) -> float:
    return report.nanmean(float(v) for v in values if v is not None and np.isfinite(float(v)))


def seed_table(robots: list[Mapping], teams: list[Mapping]) -> list[dict[str, Any]]:
    """One row per (method, setting, seed): the final metrics over its evaluation episodes."""
    keys = ["method", *SETTING, "seed"]
    team_groups = report.group_by([t for t in teams if t["phase"] == "eval"], keys)
    train_groups = report.group_by([r for r in robots if r["phase"] == "train"], keys)
    rows = []
    for key, grp in report.group_by([r for r in robots if r["phase"] == "eval"], keys).items():
        arrived = [r for r in grp if r["success"]]
        tg = team_groups.get(key, [])
        rows.append(
            {
                **dict(zip(keys, key)),
                "robot_episodes": len(grp),
                "completion": float(np.mean([bool(r["success"]) for r in grp])),
                "steps_to_goal": _finite_mean(r["steps"] for r in arrived),
                **{
                    f"contacts_{p}": float(np.mean([r[f"contacts_{p}"] for r in grp]))
                    for p in ("obstacle", "wall", "robot")
                },
                "timeout_rate": float(np.mean([bool(r["timeout"]) for r in grp])),
                "path_efficiency": _finite_mean(r["path_efficiency"] for r in arrived),
                "min_separation": _finite_mean(r["min_separation"] for r in grp),
                "team_success": float(np.mean([bool(t["team_success"]) for t in tg])) if tg else math.nan,
                "makespan": _finite_mean(t["makespan"] for t in tg),
                "train_completion": _finite_mean(bool(r["success"]) for r in train_groups.get(key, [])),
            }
        )
    return rows


def results_table(seed_rows: list[Mapping]) -> list[dict[str, Any]]:
    """Mean and 95 % CI over seeds of every metric per (method, setting)."""
    rows = []
    for key, grp in report.group_by(seed_rows, ["method", *SETTING]).items():
        row: dict[str, Any] = {**dict(zip(["method", *SETTING], key)), "seeds": len(grp)}
        for m in METRICS:
            mean, lo, hi, n = report.mean_ci(g[m] for g in grp)
            row.update({m: mean, f"{m}_lo": lo, f"{m}_hi": hi})
        rows.append(row)
    return rows


def curves_table(robots: list[Mapping], window: int) -> list[dict[str, Any]]:
    """Learning curves: completion and steps to goal per window of training periods, mean, CI over seeds."""
    rows = []
    train = [r for r in robots if r["phase"] == "train"]
    for key, grp in report.group_by(train, ["method", *SETTING]).items():
        per_seed = report.group_by(grp, ["seed"])
        n_ep = max(r["episode"] for r in grp) + 1
        for w0 in range(0, n_ep, window):

            def inside(rows_, w0=w0):
                return [r for r in rows_ if w0 <= r["episode"] < w0 + window]

            comp = report.mean_ci(
                [np.mean([bool(r["success"]) for r in inside(g)]) for g in per_seed.values()]
            )
            steps = report.mean_ci(
                [_finite_mean(r["steps"] for r in inside(g) if r["success"]) for g in per_seed.values()]
            )
            rows.append(
                {
                    **dict(zip(["method", *SETTING], key)),
                    "period": w0 + min(window, n_ep - w0) / 2,
                    "completion": comp[0],
                    "completion_lo": comp[1],
                    "completion_hi": comp[2],
                    "steps_to_goal": steps[0],
                    "steps_to_goal_lo": steps[1],
                    "steps_to_goal_hi": steps[2],
                }
            )
    return rows


def tests_table(seed_rows: list[Mapping]) -> list[dict[str, Any]]:
    """Paired tests over seeds, per setting and metric: every method against ``layered:ra`` and, for the
    others, against ``layered:pqa``."""
    methods = list(dict.fromkeys(r["method"] for r in seed_rows))
    refs = [m for m in ("layered:ra", "layered:pqa") if m in methods]
    rows = []
    for setting, grp in report.group_by(seed_rows, list(SETTING)).items():
        by = {(r["method"], r["seed"]): r for r in grp}
        for ref in refs:
            for m in methods:
                if m in refs[: refs.index(ref) + 1]:
                    continue
                seeds = sorted({s for (mm, s) in by if mm == m} & {s for (mm, s) in by if mm == ref})
                for metric in TESTED:
                    res = report.compare(
                        [by[(m, s)][metric] for s in seeds],
                        [by[(ref, s)][metric] for s in seeds],
                        paired=True,
                    )
                    rows.append(
                        {
                            **dict(zip(SETTING, setting)),
                            "method": m,
                            "reference": ref,
                            "metric": metric,
                            **res,
                            "verdict": report.verdict(res),
                        }
                    )
    return rows


# ---------------------------------------------------------------------------------------- figures
def robots(n: int) -> str:
    """``"1 robot"``, ``"8 robots"``."""
    return f"{n} robot{'' if n == 1 else 's'}"


def panel_name(setting: Sequence[Any]) -> str:
    """``"random, 10 % obstacles, 8 robots"`` for a (scenario, density, agent count) setting."""
    scen, d, n = setting
    return f"{scen}, {100 * d:g} % obstacles, {robots(n)}"


def _figures(out: Path, results: list[Mapping], curves: list[Mapping]) -> dict[str, Path]:
    figs: dict[str, Path] = {}
    if curves:
        panels: dict[str, dict[str, tuple]] = {}
        for key, grp in report.group_by(curves, ["method", *SETTING]).items():
            panels.setdefault(panel_name(key[1:]), {})[key[0]] = tuple(
                [g[c] for g in grp] for c in ("period", "completion", "completion_lo", "completion_hi")
            )
        figs["learning"] = plots.plot_curves(
            dict(list(panels.items())[:9]),
            out / "learning_curves.png",
            "training period",
            "completion rate (train)",
            ylim=(-0.02, 1.02),
        )
    agent_counts = sorted({r["n_agents"] for r in results})
    n_show = 8 if 8 in agent_counts else agent_counts[-1]
    for metric in ("completion", "contacts_robot", "team_success", "steps_to_goal"):
        bars: dict[str, dict[str, dict[str, tuple]]] = {}
        for r in results:
            if r["n_agents"] != n_show:
                continue
            bars.setdefault(f"{r['scenario']}, {robots(n_show)}", {}).setdefault(
                f"{100 * r['density']:g} %", {}
            )[r["method"]] = (r[metric], r[f"{metric}_lo"], r[f"{metric}_hi"])
        figs[f"final_{metric}"] = plots.plot_bars(
            bars,
            out / f"final_{metric}.png",
            METRICS[metric][0],
            title=f"{METRICS[metric][0]} (greedy evaluation, 95 % CI over seeds)",
        )
    if len(agent_counts) > 1:
        for metric in ("completion", "contacts_robot", "team_success"):
            panels = {}
            for key, grp in report.group_by(results, ["method", "scenario", "density"]).items():
                grp = sorted(grp, key=lambda r: r["n_agents"])
                panels.setdefault(f"{key[1]}, {100 * key[2]:g} % obstacles", {})[key[0]] = tuple(
                    [g[c] for g in grp] for c in ("n_agents", metric, f"{metric}_lo", f"{metric}_hi")
                )
            figs[f"congestion_{metric}"] = plots.plot_curves(
                panels, out / f"congestion_{metric}.png", "robots in the world", METRICS[metric][0], logx=True
            )
    return figs


def _replay(out: Path, records: list[Mapping], make_gif: bool) -> str:
    """Trajectory picture and GIF of one recorded evaluation episode, replayed through the env from its
    recorded actions; returns a sentence saying which episode and whether the replay matched."""
    from experiments.crowd import CrowdSpec, make_env

    recs = [r for r in records if r["result"].get("replay")]
    if not recs:
        return "No evaluation episode was recorded."
    pref = [r for r in recs if r["spec"]["strategy"] == "pqa"] or recs
    rec = pref[0]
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
        acts = {a: int(row[i]) for i, a in enumerate(env.possible_agents) if a in env.agents}
        env.step(acts)
        worst = max(worst, float(np.max(np.abs(env.positions - positions[t + 1]))))
        if make_gif and (t % stride == 0 or t == len(rp["actions"]) - 1):
            frames.append(env.render())
    title = f"{spec.method}, {panel_name((spec.scenario, spec.density, spec.n_agents))}, greedy evaluation"
    plots.plot_trajectories(
        env.world.obstacles,
        positions,
        np.asarray(rp["goals"]),
        out / "trajectory.png",
        (env.config.world.width, env.config.world.height),
        title,
        env.config.robot.radius,
    )
    if make_gif:
        plots.save_gif(frames, out / "episode.gif", fps=15)
    match = (
        "the replay through the env matched the recorded positions exactly"
        if worst < 0.01
        else f"the replay through the env drifted from the recorded positions by up to {worst:.2f} units"
    )
    return (
        f"`trajectory.png`{' and `episode.gif`' if make_gif else ''} show the first evaluation episode of "
        f"{spec.method}, {panel_name((spec.scenario, spec.density, spec.n_agents))}, seed {spec.seed}; "
        f"{match}."
    )


# ---------------------------------------------------------------------------------------- the report
def build_report(out: Path, records: list[Mapping], args: Namespace) -> dict[str, Any]:
    """Write every table, figure and ``summary.md``; return what the terminal table needs."""
    tables = collect_tables(records, SPEC_COLUMNS)
    robots, teams = tables.get("robots", []), tables.get("teams", [])
    for row in robots + teams:
        row["method"] = _method(row)
    atomic_write_csv(out / "robots.csv", robots)
    atomic_write_csv(out / "teams.csv", teams)
    seeds = seed_table(robots, teams)
    results = results_table(seeds)
    curves = curves_table(robots, max(1, args.train_periods // 10))
    tests = tests_table(seeds)
    for name, rows in (("per_seed", seeds), ("results", results), ("curves", curves), ("tests", tests)):
        atomic_write_csv(out / f"{name}.csv", rows)
    figs = _figures(out, results, curves)
    replay_note = _replay(out, records, make_gif=not args.no_gif)
    from experiments.crowd_summary import summary_markdown

    note = report.revision_note(records)
    text = summary_markdown(results, tests, args, replay_note, figs) + (f"\n{note}\n" if note else "")
    atomic_write_text(out / "summary.md", text)
    return {"results": results, "tests": tests, "figures": figs}


def terminal_table(summary: Mapping[str, Any]) -> str:
    """The short results table printed at the end of a run."""
    head = [
        "method",
        "scenario",
        "density",
        "robots",
        "completion",
        "steps to goal",
        "robot contacts",
        "team success",
    ]
    rows = [
        [
            r["method"],
            r["scenario"],
            f"{100 * r['density']:g} %",
            r["n_agents"],
            *(
                report.fmt_metric(r, m)
                for m in ("completion", "steps_to_goal", "contacts_robot", "team_success")
            ),
        ]
        for r in summary["results"]
    ]
    return report.markdown_table(head, rows)
