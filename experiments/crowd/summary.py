"""The words of the crowd study's ``summary.md``, one function per section; every sentence is computed
from the statistics tables of :mod:`experiments.crowd.tables`."""

from __future__ import annotations

from argparse import Namespace
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from experiments import stats
from experiments.crowd.metrics import (
    HEADLINE,
    LABELS,
    METRICS,
    PQA,
    PRIVILEGED,
    RA,
    SETTING,
    is_privileged,
    panel_name,
    setting_of,
    shown,
    trains_on_steps,
)
from experiments.crowd.spec import eval_schedule
from experiments.crowd.tables import find_test
from experiments.learning_speed import DEFINITION, speed_markdown
from experiments.tables import caption, fmt_diff, fmt_metric, group_by, markdown_table, opening, plural

# the final metrics, in three tables of a readable width
TABLES = (
    ("task", ("completion", "steps_to_goal", "steps_charged", "path_efficiency", "team_success", "makespan")),
    ("safety and encounters", ("contacts_obstacle", "contacts_wall", "contacts_robot", "collision_rate",
                               "timeout_rate", "met_rate", "min_separation")),
    ("learning", ("train_completion", "periods_to_target")),
)


def aggregation(eval_episodes: int) -> str:
    """The aggregation rule of every results table, stated in its caption."""
    episodes = plural(eval_episodes, "held-out evaluation episode") if eval_episodes else "held-out evaluation episodes"
    return (f"Each cell: the mean over seeds of one value per seed (a seed's value pools the robots of its "
            f"{episodes} at the last evaluation), with its 95 % "
            "t-interval over seeds (clipped to the metric's range) in brackets; [n/a]: one seed, no interval; "
            "\"(k of n seeds)\": the metric was undefined for the other seeds (conditional metrics, e.g. steps "
            "when no robot arrived).")


def comparison_sentence(t: Mapping, metric: str, a: str, b: str) -> str:
    """``"completion rate: PQA is better than RA (PQA - RA = ...; paired t p = ..., Holm p = ...; Wilcoxon
    p = ...)"``, or "no detectable difference", or no verdict at all when there are fewer than
    ``stats.MIN_UNITS`` seeds or the run is a smoke run. The decision is the row's own (after Holm)."""
    label, better = LABELS[metric]
    if not t:
        return f"{label}: not compared"
    d = stats.decision(t)
    if d == "no data":
        return f"{label}: no data"
    over = f"over {plural(int(t['n']), 'seed')}"
    if int(t["n"]) < int(t.get("seeds", t["n"])):
        over += f" of {int(t['seeds'])} (the others undefined for one of the two)"
    if "tasks" in t:
        over += f", {plural(int(t['tasks']), 'robot-task')} both arrived on"
    numbers = f"{a} - {b} = {fmt_diff(t)} {over}; {stats.p_text(t)}"
    if d == "smoke run":
        return f"{label}: no verdict (smoke run) ({numbers})"
    if d == "too few units":
        return f"{label}: no verdict from {plural(int(t['n']), 'seed')} (fewer than {stats.MIN_UNITS}) ({numbers})"
    if d == "no detectable difference":
        return f"{label}: no detectable difference between {a} and {b} ({numbers})"
    if better is None:
        return f"{label}: {a} is {d} than {b} ({numbers})"
    good = (d == "higher") == (better == "higher")
    return f"{label}: {a} is {'better' if good else 'worse'} than {b} ({numbers})"


def title(methods: Sequence[str]) -> str:
    """The summary's title: the question when PQA and RA learn, what ran otherwise (never "learning" when
    nothing learned)."""
    if PQA in methods and RA in methods:
        return "Crowd study: does PQA beat random selection when every obstacle is a learning robot?"
    learners = [m for m in methods if m.startswith("layered:") or trains_on_steps(m)]
    if learners:
        return f"Crowd study: {', '.join(shown(m) for m in methods)} learning among each other"
    return f"Crowd study: {', '.join(shown(m) for m in methods)} (no learning in this study)"


def header(args: Namespace, methods: Sequence[str], heldout: Mapping[str, int], family_size: int) -> list[str]:
    lines = opening(title(methods), args.quick, args.seeds, stats.MIN_UNITS)
    lines += [
        f"Every robot learns at once and every other robot is a moving obstacle to it. Methods: "
        f"{', '.join(shown(m) for m in methods)}; scenarios {', '.join(args.scenario)}; densities "
        f"{', '.join(f'{100 * d:g} %' for d in args.densities)}; robots {', '.join(map(str, args.agents))}; "
        f"{plural(args.seeds, 'seed')} per setting; {plural(args.train_periods, 'training period')} (learning). "
        f"{eval_schedule(args.eval_every).capitalize()}, a frozen copy of "
        f"each learner flies the same {plural(args.eval_episodes, 'held-out evaluation task')} greedily (no "
        f"learning, no effect on training), at most {args.max_steps} steps an episode; {_heldout(heldout)} The "
        "final metrics are those of the last "
        "evaluation. Every method meets the same maps, starts and goals per seed.",
        "",
        "**Statistics.** The unit is the seed: each metric is first reduced to one value per seed (its robots "
        "and episodes pooled), then averaged over seeds with a 95 % t-interval over seeds, "
        "clipped to the metric's range. Rates get this interval too, not a Wilson interval over "
        "robot-episodes: the robots of one seed share its map and learner and meet each other, so they are not "
        "independent trials. Comparisons are paired over the seeds of the table (same maps and tasks): the "
        "paired t-test is primary, the Wilcoxon signed-rank p stands beside it, and Holm's correction for "
        f"multiple tests runs over the family of {_family(family_size)}; a verdict needs a Holm-adjusted p below "
        f"{stats.ALPHA:g} and at least {stats.MIN_UNITS} seeds, otherwise the text says \"no detectable "
        "difference\" or \"no verdict\". Metrics marked "
        "*conditional* are means over a subset (steps to goal: the robots that arrived), biased towards the "
        "easy tasks of a method that arrives less often; `steps_charged` (the step limit charged to every "
        "robot that did not arrive) and the paired steps over the robot-tasks both methods arrived on are "
        "their unbiased complements.",
        "",
    ]
    privileged = [m for m in methods if is_privileged(m)]
    if privileged:
        lines += [f"**Privileged baselines**: {', '.join(shown(m) for m in privileged)} "
                  f"({'; '.join(PRIVILEGED[m.split(':')[0]] for m in privileged)}). They are upper references, "
                  "not peers of the observation-only methods (the learners, APF, random).", ""]
    return lines


def _family(size: int) -> str:
    if size == 0:
        return "every test of this summary (here none could be computed: too few seeds)"
    return f"all {plural(size, 'test')} of this summary that could be computed (`tests.csv`, column `p_holm`)"


def _heldout(heldout: Mapping[str, int]) -> str:
    seen, total = heldout.get("seen_in_training", 0), heldout.get("eval_tasks", 0)
    if not seen:
        return f"none of the {total} evaluation tasks (over all runs) was a training task of its run."
    return (f"**{seen} of the {total} evaluation tasks (over all runs) were also training tasks** (scenarios "
            "whose starts and goals are fixed slots repeat every task), so those evaluations are not held out.")


def learning_speed(speed: Sequence[Mapping], tests: Sequence[Mapping], settings: Sequence[tuple]) -> list[str]:
    lines = ["## Learning speed (greedy evaluation curve)", "", f"{DEFINITION} The score is the greedy completion "
             "rate on the held-out tasks; `learning_curves.png` shows the curves, `eval_curve.csv` the numbers.", ""]
    if not speed:
        return lines + ["- no learning method was run.", ""]
    for s in settings:
        rows = [r for r in speed if setting_of(r) == s]
        if rows:
            lines += [*caption(f"{panel_name(s)}. Plateau and target: means over seeds of the greedy completion "
                               "rate; periods to target: mean over seeds with its 95 % t-interval over "
                               "seeds."),
                      speed_markdown(rows), ""]
            t = find_test(tests, s, PQA, RA, "periods_to_target")
            if t:
                lines += [f"- {comparison_sentence(t, 'periods_to_target', 'PQA', 'RA')}.", ""]
    return lines


def final_metrics(results: Sequence[Mapping], eval_episodes: int) -> list[str]:
    lines = ["## Final metrics (greedy evaluation)", ""]
    for name, metrics in TABLES:
        head = ["method", "setting", "seeds"] + [METRICS[m][0] for m in metrics]
        rows = [[shown(r["method"]), panel_name(setting_of(r)), r["seeds"]] + [fmt_metric(r, m) for m in metrics]
                for r in results]
        lines += [*caption(f"{name.capitalize()}. {aggregation(eval_episodes)}"), markdown_table(head, rows), ""]
    return lines


def pqa_vs_ra(tests: Sequence[Mapping], methods: Sequence[str], settings: Sequence[tuple]) -> list[str]:
    lines = ["## PQA against RA", ""]
    if PQA not in methods or RA not in methods:
        return lines + ["- not run (give --strategies pqa,ra with the layered policy).", ""]
    lines += ["Paired over seeds (PQA - RA); p-values of the paired t-test, Holm-adjusted over the summary's family "
              "of tests, and of the Wilcoxon signed-rank test.", ""]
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
                    lines.append(f"- {panel_name(s)}: {comparison_sentence(t, 'completion', shown(m), ref)}.")
    return lines + [""]


def ranking(results: Sequence[Mapping], methods: Sequence[str], settings: Sequence[tuple],
            eval_episodes: int) -> list[str]:
    if len({r["method"].split(":")[0] for r in results}) < 2 and len(methods) <= 2:
        return []
    lines = ["## Comparison of methods (ranked by mean completion; see the tests above for which differences "
             "are detectable)", ""]
    head = ["method", "completion", "steps to goal (conditional: arrived)", "steps, non-arrivals at the limit",
            "contacts (obst + wall + robot)", "path efficiency (conditional: arrived)", "team success"]
    for s in settings:
        grp = sorted((r for r in results if setting_of(r) == s),
                     key=lambda r: -r["completion"] if np.isfinite(r["completion"]) else 0.0)
        rows = [[shown(r["method"]), fmt_metric(r, "completion"), fmt_metric(r, "steps_to_goal"),
                 fmt_metric(r, "steps_charged"),
                 f"{r['contacts_obstacle'] + r['contacts_wall'] + r['contacts_robot']:.3g}",
                 fmt_metric(r, "path_efficiency"), fmt_metric(r, "team_success")] for r in grp]
        lines += [*caption(f"{panel_name(s)}. {aggregation(eval_episodes)} Contacts: the sum of the three means "
                           "per robot-episode."), markdown_table(head, rows), ""]
    return lines


def encounters(results: Sequence[Mapping], neighbor_range: float, eval_episodes: int) -> list[str]:
    """Do robots meet? The share of robot-episodes with another robot in sensing range, per setting."""
    lines = ["## Encounters: do the robots meet?", "",
             f"A robot *met* another in an evaluation episode when one came within its neighbour-sensing range "
             f"({neighbor_range:g} units, centre to centre); min separation is the closest rim-to-rim gap, over the "
             "robots that met one (conditional).", ""]
    head = ["setting", "method", "met another robot (share of robot-episodes)", "robot contacts / robot",
            "min separation (conditional: robots that met one)"]
    rows = [[panel_name(setting_of(r)), shown(r["method"]), fmt_metric(r, "met_rate"), fmt_metric(r, "contacts_robot"),
             fmt_metric(r, "min_separation")] for r in results]
    return lines + [*caption(aggregation(eval_episodes)), markdown_table(head, rows), ""]


def _trend(xs: Sequence[float], ys: Sequence[float]) -> str:
    ok = [(x, y) for x, y in zip(xs, ys) if np.isfinite(y)]
    if len(ok) < 2:
        return "not measurable"
    from scipy import stats as sps

    tail = ""
    if len(ok) >= 3 and len({y for _, y in ok}) > 1:
        tail = f" (Spearman rho = {sps.spearmanr([x for x, _ in ok], [y for _, y in ok]).statistic:+.2f})"
    return f"{' -> '.join(f'{y:.3g}' for _, y in ok)} for {', '.join(str(x) for x, _ in ok)} robots{tail}"


def congestion(results: Sequence[Mapping], dynamic_avoidance: bool, eval_episodes: int) -> list[str]:
    """The sweep over robot counts: the dynamic-avoidance subtask's report when the world has no obstacles."""
    title = ("## Dynamic avoidance: robot-robot contacts and separation against robot count" if dynamic_avoidance
             else "## Congestion: metrics against robot count")
    lines = [title, ""]
    counts = sorted({r["n_agents"] for r in results})
    if len(counts) < 2:
        return lines + [f"- one agent count ({counts[0]}); sweep with --agents 1,2,4,8,16,32, or run the "
                        "dynamic-avoidance subtask with --dynamic-avoidance, for the curve.", ""]
    head = ["robots", "method", "robot contacts / robot", "min separation (conditional)", "met another robot",
            "completion"]
    for (scen, d), grp in group_by(results, ["scenario", "density"]).items():
        grp = sorted(grp, key=lambda r: (r["n_agents"], r["method"]))
        rows = [[r["n_agents"], shown(r["method"]), fmt_metric(r, "contacts_robot"), fmt_metric(r, "min_separation"),
                 fmt_metric(r, "met_rate"), fmt_metric(r, "completion")] for r in grp]
        lines += [*caption(f"{scen}, {100 * d:g} % obstacles. {aggregation(eval_episodes)}"),
                  markdown_table(head, rows), ""]
        for (method,), mg in group_by(grp, ["method"]).items():
            xs = [g["n_agents"] for g in mg]
            trend = {m: _trend(xs, [g[m] for g in mg]) for m in ("contacts_robot", "min_separation", "completion")}
            lines.append(f"- {shown(method)}: robot contacts per robot {trend['contacts_robot']}; min separation "
                         f"{trend['min_separation']}; completion {trend['completion']} (means over seeds; Spearman "
                         "rho over the robot counts, a description, not a test).")
        lines.append("")
    return lines


def contacts(results: Sequence[Mapping]) -> list[str]:
    lines = ["## What the contacts were", "", "Means over seeds of the contacts per robot-episode, by partner.", ""]
    for r in results:
        where = f"{shown(r['method'])}, {panel_name(setting_of(r))}"
        parts = {p: r[f"contacts_{p}"] for p in ("obstacle", "wall", "robot")}
        total = sum(parts.values())
        timeouts = (f"timeouts {100 * r['timeout_rate']:.0f} % of robots" if np.isfinite(r["timeout_rate"])
                    else "timeouts not measured")
        if not np.isfinite(total) or total == 0:
            lines.append(f"- {where}: no contacts; {timeouts}.")
            continue
        top = max(parts, key=parts.get)
        lines.append(f"- {where}: {total:.2f} contacts per robot-episode, mostly with {top}s "
                     f"({100 * parts[top] / total:.0f} %); {timeouts}.")
    return lines + [""]


def _nearest(rows: Sequence[Mapping], x: str, at: float) -> Mapping:
    return min((r for r in rows if np.isfinite(r[x])), key=lambda r: abs(r[x] - at))


def experience(curve: Sequence[Mapping], args: Namespace) -> list[str]:
    """Tabular and deep learners at equal experience and time: only when a policy trained in agent-steps ran."""
    by_method = group_by(sorted(curve, key=lambda r: r["point"]), ["method", *SETTING])
    deep = sorted({m for (m, *_), rows in by_method.items() if trains_on_steps(m) and len(rows) > 1})
    if not deep:
        return []
    lines = ["## Experience and time: the layered learner and the deep policies", "",
             f"{', '.join(deep)} trained for {args.train_steps} agent-steps per run on {args.train_worlds} worlds of "
             "the batched env, every world on the run's map, each world episode the next task of the run's training "
             f"tasks (the layered learner's, in order), evaluated every {args.eval_every_steps} agent-steps on the "
             f"same held-out tasks; the layered learner trained for {args.train_periods} periods. Agent-steps are "
             "steps of live robots, seconds the wall-clock time of training (evaluations left out); means over "
             "seeds. 'At equal experience' and 'at equal time' give each layered method's greedy completion at its "
             "evaluation nearest to the deep policy's final agent-steps and seconds (`learning_experience.png`).", ""]
    head = ["method", "agent-steps", "training seconds", "final greedy completion", "layered at equal experience",
            "layered at equal time"]
    for setting in dict.fromkeys(tuple(r[k] for k in SETTING) for r in curve):
        learners = {m: rows for (m, *s), rows in by_method.items() if tuple(s) == setting and len(rows) > 1}
        layered = {m: rows for m, rows in learners.items() if not trains_on_steps(m)}
        table = []
        for m, rows in learners.items():
            end = rows[-1]
            near = [["", ""]] if not trains_on_steps(m) else [[
                ", ".join(f"{lm} {_nearest(lr, x, end[x])['completion']:.3g}" for lm, lr in layered.items()) or "n/a"
                for x in ("agent_steps", "train_seconds")]]
            table.append([m, f"{end['agent_steps']:.0f}", f"{end['train_seconds']:.3g}", fmt_metric(end, "completion"),
                          *near[0]])
        lines += [*caption(f"{panel_name(setting)}. Agent-steps and seconds: means over seeds at the final "
                           "evaluation; completion: mean over seeds with its 95 % t-interval; the layered "
                           "columns: means over seeds."),
                  markdown_table(head, table), ""]
    return lines


def files(replay_note: str, figs: Mapping[str, Path], provenance_note: str) -> list[str]:
    return [
        "## Pictures, files and provenance", "", replay_note, "",
        "- tables: `robots.csv` (every robot of every episode, train and eval), `teams.csv` (every episode), "
        "`eval_curve_per_seed.csv`, `eval_curve.csv` (the greedy evaluation curve), `learning_speed.csv`, "
        "`per_seed.csv`, `results.csv`, `train_curves.csv`, `tests.csv` (every test with its raw and Holm-adjusted "
        "p); `progress.csv` (training periods, agent-steps and seconds before every evaluation; the curve carries "
        "them too)",
        f"- figures: {', '.join(f'`{p.name}`' for p in figs.values())}; `report.html` holds this text with every "
        "figure in one file",
        "- `config.json`: arguments, env configs, the full resolved config of every policy, every run's spec and "
        "seeds, package versions, git revision; `identity.json`: the arguments that decide the results (`--out` "
        "this directory resumes only with the same); `runs/`: one result file per finished run",
        f"- {provenance_note}", "",
    ]


def summary_markdown(results: list[Mapping], tests: list[Mapping], speed: list[Mapping], heldout: Mapping[str, int],
                     args: Namespace, replay_note: str, figs: Mapping[str, Path], provenance_note: str,
                     neighbor_range: float, curve: Sequence[Mapping] = (), learner_lines: Sequence[str] = (),
                     notes: Sequence[str] = ()) -> str:
    """The whole ``summary.md``: the sections above in order (``learner_lines``: the layered learner's own
    sections, :mod:`experiments.crowd.learner`, before the files)."""
    methods = list(dict.fromkeys(r["method"] for r in results))
    settings = list(dict.fromkeys(tuple(r[k] for k in SETTING) for r in results))
    family = max((int(t.get("family_size", 0)) for t in tests), default=0)
    ep = args.eval_episodes
    lines = [*header(args, methods, heldout, family), *notes, *learning_speed(speed, tests, settings),
             *experience(curve, args), *final_metrics(results, ep), *pqa_vs_ra(tests, methods, settings),
             *ablations(tests, methods, settings), *ranking(results, methods, settings, ep),
             *encounters(results, neighbor_range, ep), *congestion(results, args.dynamic_avoidance, ep),
             *contacts(results), *learner_lines, *files(replay_note, figs, provenance_note)]
    return "\n".join(lines)


def study_header(args: Namespace, methods: Sequence[str], heldout: Mapping[str, int]) -> list[str]:
    """The opening of a study trained for a budget of agent-steps: the question, the design and the
    pre-registered endpoints, before any number."""
    from experiments.crowd.endpoints import THRESHOLD

    settings = [panel_name(tuple(s)) for s in args.settings]
    lines = opening(title(methods), args.quick, args.seeds, stats.MIN_UNITS)
    lines += [
        f"**Design.** Every robot of a world learns at once and every other robot is a moving obstacle to it. "
        f"Settings: {'; '.join(settings)}. Methods: {', '.join(shown(m) for m in methods)}. "
        f"{plural(args.seeds, 'seed')} per setting (a seed: a map, the training and held-out tasks, the learners' "
        f"generators; every method meets the same ones). Each learner trains for {args.budget:,} agent-steps (steps "
        "of live robots) and a frozen copy flies the held-out tasks greedily after 128, 256, ... agent-steps and at "
        f"the budget (at most {args.max_steps} steps an episode); {_heldout(heldout)}",
        "",
        "**Endpoints, fixed before the run** (one value per seed, compared paired over seeds): *learning "
        "efficiency* -- the area under the greedy completion curve over log2 agent-steps from 128 to the budget, "
        f"normalised to [0, 1], and the agent-steps until greedy completion first reaches {THRESHOLD:g}; *online "
        "performance*, where the selection strategy acts -- the share of training robot-periods that reached "
        "their goal, and contacts per 1,000 training agent-steps with robots and with obstacles; *final greedy "
        "completion*. The primary family is PQA against RA on the area and on online completion, every setting; "
        f"Holm's correction runs within each family; a difference is a verdict at Holm p < {stats.ALPHA:g}, "
        f"equivalence needs both one-sided tests within +-{stats.MARGIN:g} after Holm.",
        "",
    ]
    return lines


def study_markdown(results: list[Mapping], tests: list[Mapping], endpoint_rows: list[Mapping],
                   heldout: Mapping[str, int], args: Namespace, replay_note: str, figs: Mapping[str, Path],
                   provenance_note: str, neighbor_range: float, learner_lines: Sequence[str] = (),
                   notes: Sequence[str] = ()) -> str:
    """``summary.md`` of a budget study: the answer first (headline table, key figure, power, what explains
    it, congestion), then the descriptive tables."""
    from experiments.crowd import headline

    methods = list(dict.fromkeys(r["method"] for r in results))
    settings = list(dict.fromkeys(tuple(r[k] for k in SETTING) for r in results))
    ep = args.eval_episodes or 0
    key = []
    if "steps" in figs:
        key = [f"![greedy completion against training agent-steps]({figs['steps'].name})", "",
               f"*`{figs['steps'].name}`: greedy completion on the held-out tasks against training agent-steps, "
               "one panel per setting; means over seeds with 95 % t-intervals; solid lines the competent learner, "
               "dashed the learner as published, grey horizontal lines the methods without training.*", ""]
    lines = [*study_header(args, methods, heldout), *notes, *headline.headline_section(tests, args.seeds, args.quick),
             *key, *headline.power_section(tests, args.seeds), *headline.explain_section(tests),
             *headline.congestion_section(endpoint_rows), *final_metrics(results, ep),
             *ranking(results, methods, settings, ep), *encounters(results, neighbor_range, ep),
             *congestion(results, args.dynamic_avoidance, ep), *contacts(results), *learner_lines,
             *files(replay_note, figs, provenance_note)]
    return "\n".join(lines)


def checkpoint_notes(records: Sequence[Mapping]) -> list[str]:
    """For every saved policy the study evaluated (``--policy NAME:PATH``): what it was trained on, and the
    settings here that differ from it (or that its folder does not say)."""
    from experiments.crowd.spec import method_name
    from experiments.crowd.trained import trained_on

    flown: dict[str, set] = {}
    for r in records:
        spec = r["spec"]
        if spec.get("checkpoint"):
            flown.setdefault(spec["checkpoint"], set()).add((spec["policy"], spec["scenario"], spec["density"],
                                                             spec["n_agents"], spec["max_steps"]))
    lines = []
    for folder, where in flown.items():
        policy = next(iter(where))[0]
        name = method_name(policy, "-", folder)
        got = trained_on(folder)
        here = "; ".join(f"{panel_name((s, d, n))}, {m} steps" for _, s, d, n, m in sorted(where))
        if got is None:
            lines.append(f"- **{name}** is a saved policy whose folder does not record what it was trained on "
                         f"(no `trained_on.json`); it flies {here} without training.")
            continue
        trained = (got.get("scenario"), got.get("density"), got.get("n_agents"), got.get("max_steps"))
        other = [w for w in sorted(where) if w[1:] != trained]
        what = (f"{panel_name(trained[:3])}, {trained[3]} steps, seed {got.get('seed')}, "
                f"{got.get('train_steps') or 0:,} agent-steps")
        if other:
            lines.append(f"- **{name}** was trained on {what}; **here it flies settings it was not trained for**: "
                         + "; ".join(f"{panel_name((s, d, n))}, {m} steps" for _, s, d, n, m in other) + ".")
        else:
            lines.append(f"- **{name}** was trained on {what}, the setting it flies here, without training.")
    return [*lines, ""] if lines else []
