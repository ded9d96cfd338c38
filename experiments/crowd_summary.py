"""The words of the crowd study's ``summary.md``: every sentence is computed from the result tables."""

from __future__ import annotations

import math
from argparse import Namespace
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from experiments import report
from experiments.crowd_report import METRICS, SETTING, panel_name, robots

SHOWN = (
    "completion",
    "steps_to_goal",
    "contacts_obstacle",
    "contacts_wall",
    "contacts_robot",
    "timeout_rate",
    "path_efficiency",
    "min_separation",
    "team_success",
    "makespan",
    "train_completion",
)


def _test(tests: Sequence[Mapping], setting: tuple, method: str, ref: str, metric: str) -> Mapping:
    for t in tests:
        if (tuple(t[k] for k in SETTING), t["method"], t["reference"], t["metric"]) == (
            setting,
            method,
            ref,
            metric,
        ):
            return t
    return {}


def _sentence(t: Mapping, metric: str, a: str, b: str) -> str:
    if not t:
        return f"{METRICS[metric][0]}: not compared"
    better = METRICS[metric][1]
    diff = t.get("diff", math.nan)
    p = t.get("paired_p", math.nan)
    if not np.isfinite(diff):
        return f"{METRICS[metric][0]}: no data"
    good = (diff > 0) if better == "higher" else (diff < 0)
    side = "better" if good else "worse" if diff != 0 else "no different"
    sig = (
        "too few seeds to test"
        if not np.isfinite(p)
        else f"{'significant' if p < 0.05 else 'not significant'}, paired p = {p:.2g}"
    )
    than = " than" if diff != 0 else " from"
    return f"{METRICS[metric][0]}: {a} is {side}{than} {b} ({a} - {b} = {report.fmt_diff(t)}; {sig})"


def _trend(xs: Sequence[float], ys: Sequence[float]) -> str:
    ok = [(x, y) for x, y in zip(xs, ys) if np.isfinite(y)]
    if len(ok) < 2:
        return "not measurable"
    (x0, y0), (x1, y1) = ok[0], ok[-1]
    from scipy import stats

    rho = stats.spearmanr([x for x, _ in ok], [y for _, y in ok]).statistic if len(ok) >= 3 else math.nan
    word = "rises" if y1 > y0 else "falls" if y1 < y0 else "stays"
    tail = f", Spearman rho = {rho:+.2f}" if np.isfinite(rho) else ""
    return f"{word} from {y0:.3g} ({robots(x0)}) to {y1:.3g} ({robots(x1)}){tail}"


def summary_markdown(
    results: list[Mapping], tests: list[Mapping], args: Namespace, replay_note: str, figs: Mapping[str, Path]
) -> str:
    methods = list(dict.fromkeys(r["method"] for r in results))
    settings = list(dict.fromkeys(tuple(r[k] for k in SETTING) for r in results))
    lines = [
        "# Crowd study: layered Q-learners among each other",
        "",
        f"Every robot learns at once and every other robot is a moving obstacle to it. Methods: "
        f"{', '.join(methods)}; scenarios {', '.join(args.scenario)}; densities "
        f"{', '.join(f'{100 * d:g} %' for d in args.densities)}; robots {', '.join(map(str, args.agents))}; "
        f"{args.seeds} seed(s) per setting; {args.train_periods} training periods (learning) then "
        f"{args.eval_episodes} greedy evaluation episodes (no learning), at most {args.max_steps} steps an "
        "episode. Every method meets the same maps, starts and goals per seed; intervals are 95 % "
        "Student-t over seeds, tests paired t over seeds.",
        "",
        "## Final metrics (greedy evaluation)",
        "",
    ]
    head = ["method", "setting", "seeds"] + [METRICS[m][0] for m in SHOWN]
    rows = [
        [r["method"], panel_name(tuple(r[k] for k in SETTING)), r["seeds"]]
        + [report.fmt_metric(r, m) for m in SHOWN]
        for r in results
    ]
    lines += [report.markdown_table(head, rows), ""]
    lines += ["## PQA against RA", ""]
    if "layered:pqa" in methods and "layered:ra" in methods:
        for s in settings:
            lines.append(f"- {panel_name(s)}:")
            for m in ("train_completion", "completion", "steps_to_goal", "contacts_robot", "contacts_obstacle",
                      "team_success"):
                lines.append(
                    f"  - {_sentence(_test(tests, s, 'layered:pqa', 'layered:ra', m), m, 'PQA', 'RA')}."
                )
    else:
        lines.append("- not run (give --strategies pqa,ra with the layered policy).")
    others = [m for m in methods if m not in ("layered:pqa", "layered:ra")]
    if others:
        lines += ["", "## Ablations and other policies", ""]
        for s in settings:
            for m in others:
                for ref in ("layered:ra", "layered:pqa"):
                    t = _test(tests, s, m, ref, "completion")
                    if t:
                        lines.append(f"- {panel_name(s)}: {_sentence(t, 'completion', m, ref)}.")
    if len({r["method"].split(":")[0] for r in results}) > 1 or len(methods) > 2:
        lines += ["", "## Comparison of methods (ranked by completion)", ""]
        for s in settings:
            grp = sorted(
                (r for r in results if tuple(r[k] for k in SETTING) == s),
                key=lambda r: -r["completion"] if np.isfinite(r["completion"]) else 0.0,
            )
            lines += [
                f"{panel_name(s)}:",
                "",
                report.markdown_table(
                    [
                        "method",
                        "completion",
                        "steps to goal",
                        "contacts (obst + wall + robot)",
                        "path efficiency",
                        "team success",
                    ],
                    [
                        [
                            r["method"],
                            report.fmt_metric(r, "completion"),
                            report.fmt_metric(r, "steps_to_goal"),
                            f"{r['contacts_obstacle'] + r['contacts_wall'] + r['contacts_robot']:.3g}",
                            report.fmt_metric(r, "path_efficiency"),
                            report.fmt_metric(r, "team_success"),
                        ]
                        for r in grp
                    ],
                ),
                "",
            ]
    lines += ["", "## Congestion", ""]
    counts = sorted({r["n_agents"] for r in results})
    if len(counts) > 1:
        for key, grp in report.group_by(results, ["method", "scenario", "density"]).items():
            grp = sorted(grp, key=lambda r: r["n_agents"])
            xs = [g["n_agents"] for g in grp]
            lines.append(
                f"- {key[0]}, {key[1]}, {100 * key[2]:g} %: completion "
                f"{_trend(xs, [g['completion'] for g in grp])}; robot contacts per robot "
                f"{_trend(xs, [g['contacts_robot'] for g in grp])}; team success "
                f"{_trend(xs, [g['team_success'] for g in grp])}."
            )
    else:
        lines.append(
            f"- one agent count ({counts[0]}); sweep with --agents 1,2,4,8,16,32 for the congestion curve."
        )
    lines += ["", "## What the contacts were", ""]
    for r in results:
        parts = {p: r[f"contacts_{p}"] for p in ("obstacle", "wall", "robot")}
        total = sum(parts.values())
        if not np.isfinite(total) or total == 0:
            lines.append(f"- {r['method']}, {panel_name(tuple(r[k] for k in SETTING))}: no contacts.")
            continue
        top = max(parts, key=parts.get)
        lines.append(
            f"- {r['method']}, {panel_name(tuple(r[k] for k in SETTING))}: {total:.2f} contacts per "
            f"robot-episode, mostly with {top}s ({100 * parts[top] / total:.0f} %); "
            f"timeouts {100 * r['timeout_rate']:.0f} % of robots."
        )
    lines += [
        "",
        "## Pictures and files",
        "",
        replay_note,
        "",
        "- tables: `robots.csv` (every robot of every episode, train and eval), `teams.csv` (every "
        "episode), `per_seed.csv`, `results.csv`, `curves.csv`, `tests.csv`",
        f"- figures: {', '.join(f'`{p.name}`' for p in figs.values())}",
        "- `config.json`: arguments, env configs, every run's spec and seeds, package versions, git "
        "revision; `runs/`: one result file per finished run (a rerun skips them)",
        "",
    ]
    return "\n".join(lines)
