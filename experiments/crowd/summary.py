"""The words of the crowd study's ``summary.md``, one function per section; every sentence is computed
from the statistics tables of :mod:`experiments.crowd.tables`."""

from __future__ import annotations

from argparse import Namespace
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from experiments import stats
from experiments.crowd.metrics import HEADLINE, METRICS, PQA, RA, SETTING, panel_name, robots, setting_of
from experiments.crowd.tables import find_test
from experiments.tables import fmt_diff, fmt_metric, fmt_p, group_by, markdown_table, smoke_banner

SHOWN = tuple(METRICS)


def comparison_sentence(t: Mapping, metric: str, a: str, b: str) -> str:
    """``"completion rate: PQA is better than RA (PQA - RA = ...; paired t p = ..., Wilcoxon p = ...)"``, or
    "no detectable difference", or no verdict at all when there are fewer than ``stats.MIN_UNITS`` seeds."""
    label, better = METRICS[metric]
    if not t:
        return f"{label}: not compared"
    d = stats.decision(t)
    if d == "no data":
        return f"{label}: no data"
    numbers = (f"{a} - {b} = {fmt_diff(t)} over {int(t['n'])} seed(s); paired t p = {fmt_p(t['paired_p'])}, "
               f"Wilcoxon p = {fmt_p(t['wilcoxon_p'])}")
    if d == "too few units":
        return f"{label}: no verdict from {int(t['n'])} seed(s) (fewer than {stats.MIN_UNITS}) ({numbers})"
    if d == "no detectable difference":
        return f"{label}: no detectable difference between {a} and {b} ({numbers})"
    if better is None:
        return f"{label}: {a} is {d} than {b} ({numbers})"
    good = (d == "higher") == (better == "higher")
    return f"{label}: {a} is {'better' if good else 'worse'} than {b} ({numbers})"


def header(args: Namespace, methods: Sequence[str]) -> list[str]:
    lines = ["# Crowd study: layered Q-learners among each other", ""]
    lines += smoke_banner(args.quick)
    lines += [
        f"Every robot learns at once and every other robot is a moving obstacle to it. Methods: "
        f"{', '.join(methods)}; scenarios {', '.join(args.scenario)}; densities "
        f"{', '.join(f'{100 * d:g} %' for d in args.densities)}; robots {', '.join(map(str, args.agents))}; "
        f"{args.seeds} seed(s) per setting; {args.train_periods} training periods (learning) then "
        f"{args.eval_episodes} greedy evaluation episodes (no learning), at most {args.max_steps} steps an "
        "episode. Every method meets the same maps, starts and goals per seed. Each metric is first reduced "
        "to one value per seed (over that seed's evaluation episodes); tables show the mean over seeds with "
        f"a 95 % percentile-bootstrap interval; comparisons are paired over the seeds both methods have "
        f"(paired t-test, Wilcoxon signed-rank beside it), with no verdict from fewer than {stats.MIN_UNITS} "
        "seeds. No correction for multiple tests is applied yet: read single p-values near 0.05 with care.",
        "",
    ]
    return lines


def final_metrics(results: Sequence[Mapping]) -> list[str]:
    head = ["method", "setting", "seeds"] + [METRICS[m][0] for m in SHOWN]
    rows = [[r["method"], panel_name(setting_of(r)), r["seeds"]] + [fmt_metric(r, m) for m in SHOWN]
            for r in results]
    return ["## Final metrics (greedy evaluation)", "", markdown_table(head, rows), ""]


def pqa_vs_ra(tests: Sequence[Mapping], methods: Sequence[str], settings: Sequence[tuple]) -> list[str]:
    lines = ["## PQA against RA", ""]
    if PQA not in methods or RA not in methods:
        return lines + ["- not run (give --strategies pqa,ra with the layered policy).", ""]
    for s in settings:
        lines.append(f"- {panel_name(s)}:")
        lines += [f"  - {comparison_sentence(find_test(tests, s, PQA, RA, m), m, 'PQA', 'RA')}." for m in HEADLINE]
    return lines + [""]


def ablations(tests: Sequence[Mapping], methods: Sequence[str], settings: Sequence[tuple]) -> list[str]:
    others = [m for m in methods if m not in (PQA, RA)]
    if not others:
        return []
    lines = ["## Ablations and other policies", ""]
    for s in settings:
        for m in others:
            for ref in (RA, PQA):
                t = find_test(tests, s, m, ref, "completion")
                if t:
                    lines.append(f"- {panel_name(s)}: {comparison_sentence(t, 'completion', m, ref)}.")
    return lines + [""]


def ranking(results: Sequence[Mapping], methods: Sequence[str], settings: Sequence[tuple]) -> list[str]:
    if len({r["method"].split(":")[0] for r in results}) < 2 and len(methods) <= 2:
        return []
    lines = ["## Comparison of methods (ranked by mean completion; see the tests above for which differences "
             "are detectable)", ""]
    head = ["method", "completion", "steps to goal (arrived)", "contacts (obst + wall + robot)", "path efficiency",
            "team success"]
    for s in settings:
        grp = sorted((r for r in results if setting_of(r) == s),
                     key=lambda r: -r["completion"] if np.isfinite(r["completion"]) else 0.0)
        rows = [[r["method"], fmt_metric(r, "completion"), fmt_metric(r, "steps_to_goal"),
                 f"{r['contacts_obstacle'] + r['contacts_wall'] + r['contacts_robot']:.3g}",
                 fmt_metric(r, "path_efficiency"), fmt_metric(r, "team_success")] for r in grp]
        lines += [f"{panel_name(s)}:", "", markdown_table(head, rows), ""]
    return lines


def _trend(xs: Sequence[float], ys: Sequence[float]) -> str:
    ok = [(x, y) for x, y in zip(xs, ys) if np.isfinite(y)]
    if len(ok) < 2:
        return "not measurable"
    from scipy import stats as sps

    pts = [f"{y:.3g} ({robots(x)})" for x, y in ok]
    tail = ""
    if len(ok) >= 3 and len({y for _, y in ok}) > 1:
        tail = f", Spearman rho = {sps.spearmanr([x for x, _ in ok], [y for _, y in ok]).statistic:+.2f}"
    return f"{' -> '.join(pts)}{tail}"


def congestion(results: Sequence[Mapping]) -> list[str]:
    lines = ["## Congestion", ""]
    counts = sorted({r["n_agents"] for r in results})
    if len(counts) < 2:
        return lines + [f"- one agent count ({counts[0]}); sweep with --agents 1,2,4,8,16,32 for the congestion "
                        "curve.", ""]
    for key, grp in group_by(results, ["method", "scenario", "density"]).items():
        grp = sorted(grp, key=lambda r: r["n_agents"])
        xs = [g["n_agents"] for g in grp]
        trend = {m: _trend(xs, [g[m] for g in grp]) for m in ("completion", "contacts_robot", "team_success")}
        lines.append(f"- {key[0]}, {key[1]}, {100 * key[2]:g} %: completion {trend['completion']}; robot contacts "
                     f"per robot {trend['contacts_robot']}; team success {trend['team_success']}.")
    return lines + [""]


def contacts(results: Sequence[Mapping]) -> list[str]:
    lines = ["## What the contacts were", ""]
    for r in results:
        where = f"{r['method']}, {panel_name(setting_of(r))}"
        parts = {p: r[f"contacts_{p}"] for p in ("obstacle", "wall", "robot")}
        total = sum(parts.values())
        if not np.isfinite(total) or total == 0:
            lines.append(f"- {where}: no contacts; timeouts {100 * r['timeout_rate']:.0f} % of robots.")
            continue
        top = max(parts, key=parts.get)
        lines.append(f"- {where}: {total:.2f} contacts per robot-episode, mostly with {top}s "
                     f"({100 * parts[top] / total:.0f} %); timeouts {100 * r['timeout_rate']:.0f} % of robots.")
    return lines + [""]


def files(replay_note: str, figs: Mapping[str, Path], provenance_note: str) -> list[str]:
    return [
        "## Pictures, files and provenance", "", replay_note, "",
        "- tables: `robots.csv` (every robot of every episode, train and eval), `teams.csv` (every episode), "
        "`per_seed.csv`, `results.csv`, `train_curves.csv`, `tests.csv`",
        f"- figures: {', '.join(f'`{p.name}`' for p in figs.values())}",
        "- `config.json`: arguments, env configs, every run's spec and seeds, package versions, git revision; "
        "`identity.json`: the arguments that decide the results (`--out` this directory resumes only with the "
        "same); `runs/`: one result file per finished run",
        f"- {provenance_note}", "",
    ]


def summary_markdown(results: list[Mapping], tests: list[Mapping], args: Namespace, replay_note: str,
                     figs: Mapping[str, Path], provenance_note: str) -> str:
    methods = list(dict.fromkeys(r["method"] for r in results))
    settings = list(dict.fromkeys(tuple(r[k] for k in SETTING) for r in results))
    lines = [*header(args, methods), *final_metrics(results), *pqa_vs_ra(tests, methods, settings),
             *ablations(tests, methods, settings), *ranking(results, methods, settings), *congestion(results),
             *contacts(results), *files(replay_note, figs, provenance_note)]
    return "\n".join(lines)
