"""The crowd study's answer first: PQA against RA on the pre-registered endpoints, what explains it, and
what the study could have seen.

Three families of paired tests over seeds (:func:`endpoint_tests`), each with Holm's correction of its own
(:func:`experiments.stats.finish_family`; a test repeating another exactly counts once):

* ``primary`` -- PQA - RA on :data:`~experiments.crowd.endpoints.PRIMARY` (learning efficiency, online
  completion) in every setting: the study's question;
* ``secondary`` -- PQA - RA on :data:`~experiments.crowd.endpoints.SECONDARY` in every setting;
* ``explanatory`` -- the contrasts of :data:`CONTRASTS` on learning efficiency and final completion: how
  much of a result is the learning (PQA against its untrained prior), the prior inside the paper's learner,
  the engineering (the competent learner against the learner as published), the dynamic prior, and where
  the learner stands against APF; and, for every arm behind an action mask (``--mask shield``), the mask's
  effect on its policy and the learner against that policy behind the same shield (:func:`mask_contrasts`).

Every row carries the difference with its t-interval (clipped to what a difference can be), the minimum
detectable effect at 80 % power and the family's most stringent Holm level, and a verdict: ``higher`` /
``lower``, ``equivalent`` (TOST within +-:data:`~experiments.stats.MARGIN` for rates and areas), or
``inconclusive``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from experiments import stats
from experiments.crowd.endpoints import CONGESTION, ENDPOINTS, PRIMARY, SECONDARY, THRESHOLD
from experiments.crowd.metrics import PQA, RA, SETTING, panel_name, setting_of, shown
from experiments.crowd.spec import unmasked
from experiments.tables import caption, group_by, markdown_table, plural

PAPER_PQA, PAPER_RA = "layered:pqa[paper]", "layered:ra[paper]"
# (method, reference, what the contrast measures): the explanatory family
CONTRASTS = (
    (PQA, "prior", "learning: PQA against its untrained prior"),
    (PAPER_PQA, PAPER_RA, "the prior, in the learner as published: PQA against RA"),
    (PQA, PAPER_PQA, "engineering: the competent learner against the published one (PQA)"),
    (RA, PAPER_RA, "engineering: the competent learner against the published one (RA)"),
    ("layered:pqa_all", PQA, "the dynamic and goal priors: PQA in every behaviour against PQA"),
    (PQA, "apf", "the learner against a potential field (APF)"),
)
EXPLAINED = ("auc", "final_completion")
FAMILIES = ("primary", "secondary", "explanatory")


def _bounds(metric: str) -> tuple[float, float]:
    lo, hi = ENDPOINTS[metric][2]
    return (-(hi - lo), hi - lo) if math.isfinite(hi) else (-math.inf, math.inf)


def _margin(metric: str) -> float | None:
    return stats.MARGIN if ENDPOINTS[metric][2] == (0.0, 1.0) else None


def endpoint_tests(rows: Sequence[Mapping], smoke: bool = False) -> list[dict[str, Any]]:
    """The three families of the module docstring over the per-seed endpoint rows (paired by seed)."""
    by_setting = group_by(rows, list(SETTING))
    families: dict[str, list[dict]] = {f: [] for f in FAMILIES}

    def test(family: str, setting: tuple, grp: Sequence[Mapping], a: str, b: str, metric: str, what: str) -> None:
        by = {(r["method"], r["seed"]): r for r in grp}
        seeds = sorted({s for (m, s) in by if m == a} & {s for (m, s) in by if m == b})
        if not seeds:
            return
        res = stats.paired_t([by[(a, s)][metric] for s in seeds], [by[(b, s)][metric] for s in seeds],
                             bounds=_bounds(metric), margin=_margin(metric))
        families[family].append({"family": family, **dict(zip(SETTING, setting)), "method": a, "reference": b,
                                 "metric": metric, "contrast": what, "seeds": len(seeds),
                                 "mean_a": float(np.nanmean([by[(a, s)][metric] for s in seeds])),
                                 "mean_b": float(np.nanmean([by[(b, s)][metric] for s in seeds])), **res})

    contrasts = (*CONTRASTS, *mask_contrasts({r["method"] for r in rows}))
    for setting, grp in by_setting.items():
        for metric in PRIMARY:
            test("primary", setting, grp, PQA, RA, metric, "PQA against RA")
        for metric in SECONDARY:
            test("secondary", setting, grp, PQA, RA, metric, "PQA against RA")
        for a, b, what in contrasts:
            for metric in EXPLAINED:
                test("explanatory", setting, grp, a, b, metric, what)
    out = []
    for family in FAMILIES:
        out += stats.finish_family(families[family], family, smoke=smoke)
    for r in out:
        r.pop("diffs", None)
    return out


def mask_contrasts(methods: set[str]) -> list[tuple[str, str, str]]:
    """The explanatory contrasts of every masked arm (``apf+shield``): against the same policy flying bare
    (what the shield does for it), and PQA against it (the learner and the policy behind the same shield:
    the comparison like for like)."""
    out = []
    for m in sorted(methods):
        base = unmasked(m)
        if base == m:
            continue
        mask = m[len(base) + 1:]
        if base in methods:
            out.append((m, base, f"the {mask}: {base} behind it against {base} bare"))
        if PQA in methods:
            out.append((PQA, m, f"the learner against {base}, both behind the {mask}"))
    return out


def _num(v: float, digits: int = 3) -> str:
    if v is None or not np.isfinite(v):
        return "n/a"
    if abs(v) < 10 ** -(digits + 1):
        return "0"
    return f"{v:.{digits}g}"


def _diff(t: Mapping) -> str:
    return f"{_num(t['diff'])} [{_num(t['diff_lo'])}, {_num(t['diff_hi'])}]"


def verdict_text(t: Mapping, a: str = "PQA", b: str = "RA") -> str:
    """The verdict in words (``a`` the method, ``b`` the reference): ``"**PQA better** (p = 0.003)"`` (Holm-
    adjusted p), ``"equivalent within +-0.05 (p = ...)"`` (Holm-adjusted TOST), ``"inconclusive (p = ...)"``."""
    d = t.get("decision", "no data")
    if d in ("higher", "lower"):
        better = ENDPOINTS[t["metric"]][1]
        good = (d == "higher") == (better == "higher")
        return f"**{a} {'better' if good else 'worse'}** (p = {t['p_holm']:.2g})"
    if d == "equivalent":
        return f"equivalent within +-{t['margin']:g} (p = {t['tost_holm']:.2g})"
    if d == "inconclusive":
        p = t.get("p_holm", math.nan)
        return f"inconclusive (p = {p:.2g})" if np.isfinite(p) else "inconclusive (no spread)"
    if d == "too few units":
        return f"no verdict ({plural(int(t.get('n', 0)), 'seed')})"
    return "no verdict (smoke run)" if d == "smoke run" else "no data"


def headline_section(tests: Sequence[Mapping], seeds: int, smoke: bool) -> list[str]:
    """The summary's first tables: per setting, PQA - RA with its interval, the smallest detectable effect
    and the verdict, for the primary endpoints, then the secondary ones."""
    rows = [t for t in tests if t["family"] in ("primary", "secondary")]
    if not rows:
        return ["## The answer: PQA against RA", "",
                "- not run (the layered learner with PQA and RA is not among the arms).", ""]
    find = {(setting_of(t), t["metric"]): t for t in rows}
    settings = list(dict.fromkeys(setting_of(t) for t in rows))
    sizes = {f: int(next((t["family_size"] for t in rows if t["family"] == f), 0)) for f in ("primary", "secondary")}
    head = ["setting"]
    for m in PRIMARY:
        head += [f"{_short(m)}: PQA / RA", "PQA - RA [95 % CI]", "smallest detectable", "verdict"]
    table = []
    for s in settings:
        cells = [panel_name(s)]
        for m in PRIMARY:
            t = find.get((s, m))
            cells += (["n/a"] * 4 if t is None else
                      [f"{_num(t['mean_a'])} / {_num(t['mean_b'])}", _diff(t), _num(t["mde"]), verdict_text(t)])
        table.append(cells)
    second = [["setting", *(_short(m) for m in SECONDARY)]]
    for s in settings:
        second.append([panel_name(s), *(f"{_diff(find[(s, m)])}: {verdict_text(find[(s, m)])}" if (s, m) in find
                                        else "n/a" for m in SECONDARY)])
    cap = (f"Paired over {plural(seeds, 'seed')} per setting (same maps, tasks and learner seeds for both). CI: "
           "Student-t interval over seeds, clipped to what a difference can be. Smallest detectable: the "
           "difference the paired t-test finds with 80 % power at the family's most stringent Holm level "
           f"(primary family of {sizes['primary']} tests). Verdict: Holm-adjusted p < {stats.ALPHA:g}, or "
           f"equivalence (two one-sided tests, margin +-{stats.MARGIN:g}) after Holm, else inconclusive.")
    cap2 = (f"Secondary endpoints, PQA - RA [95 % CI]: verdict; their own Holm family of {sizes['secondary']} tests. "
            f"Agent-steps to {THRESHOLD:g}: a seed that never reaches it counts as twice the budget.")
    lines = ["## The answer: PQA against RA", ""]
    if smoke:
        lines += ["> Smoke run: no verdicts.", ""]
    return lines + [*caption(cap), markdown_table(head, table), "", *caption(cap2),
                    markdown_table(second[0], second[1:]), ""]


def _short(metric: str) -> str:
    return {"auc": "learning efficiency (AUC)", "online_completion": "online completion",
            "final_completion": "final greedy completion",
            "steps_to_threshold": f"agent-steps to {THRESHOLD:g} completion",
            "online_robot_contacts": "robot contacts / 1k training steps",
            "online_static_contacts": "obstacle contacts / 1k training steps"}[metric]


def explain_section(tests: Sequence[Mapping]) -> list[str]:
    """How much of the result is the learning, the prior and the engineering: one sentence per contrast
    (the range of its differences over the settings and its verdicts), then one row per contrast and
    endpoint with a column per setting."""
    rows = [t for t in tests if t["family"] == "explanatory"]
    if not rows:
        return []
    settings = list(dict.fromkeys(setting_of(t) for t in rows))
    by = group_by(rows, ["contrast", "method", "reference", "metric"])
    words = []
    for (contrast, a, b, metric), grp in by.items():
        diffs = [t["diff"] for t in grp if np.isfinite(t["diff"])]
        if not diffs:
            continue
        counts = {w: sum(_word(t) == w for t in grp) for w in ("better", "worse", "equivalent", "inconclusive",
                                                                 "no verdict")}
        verdicts = ", ".join(f"{n} {d}" for d, n in counts.items() if n)
        words.append(f"- {contrast}, {_short(metric)}: {shown(a)} - {shown(b)} = {_num(min(diffs))} to "
                     f"{_num(max(diffs))} over {plural(len(grp), 'setting')} ({verdicts}).")
    head = ["contrast", "endpoint", *(panel_name(s) for s in settings)]
    table = []
    for (contrast, a, b, metric), grp in by.items():
        cell = {setting_of(t): t for t in grp}
        table.append([f"{contrast} ({shown(a)} - {shown(b)})", _short(metric),
                      *(f"{_diff(cell[s])}: {_word(cell[s])}" if s in cell else "n/a" for s in settings)])
    cap = ("Paired over seeds; its own Holm family (of "
           f"{int(rows[0]['family_size'])} tests); each cell the difference [95 % CI] and its verdict. *Learning* is "
           "PQA against the untrained learner's priors flown greedily; *the prior* is PQA against RA inside the "
           "learner as published; *engineering* is the competent learner (shield, override, fading prior, "
           "goal-relative state) against the published one.")
    return ["## What explains it: learning, the prior, the engineering", "", *words, "", *caption(cap),
            markdown_table(head, table), ""]


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %" if np.isfinite(x) else "n/a"


def _word(t: Mapping) -> str:
    d = t.get("decision", "no data")
    if d in ("higher", "lower"):
        good = (d == "higher") == (ENDPOINTS[t["metric"]][1] == "higher")
        return "better" if good else "worse"
    return {"equivalent": "equivalent", "inconclusive": "inconclusive"}.get(d, "no verdict")


def power_section(tests: Sequence[Mapping], seeds: int) -> list[str]:
    """What the study could have seen: the MDE of every primary test, and the seeds a 0.05 difference needs."""
    rows = [t for t in tests if t["family"] == "primary" and np.isfinite(t.get("sd", math.nan))]
    if not rows:
        return []
    m = int(rows[0]["family_size"])
    alpha = stats.ALPHA / max(m, 1)
    need = [stats.seeds_for(t["sd"], stats.MARGIN, alpha) for t in rows]
    mdes = [t["mde"] for t in rows]
    return ["## What this study could have seen", "",
            f"With {plural(seeds, 'seed')} per setting the primary tests detect, with 80 % power after Holm (family "
            f"of {m}: level {alpha:.2g}), differences of {_num(min(mdes))} to {_num(max(mdes))} "
            f"(median {_num(float(np.median(mdes)))}). A difference of {stats.MARGIN:g} needs {min(need)} to "
            f"{max(need)} seeds (median {int(np.median(need))}) at the measured spread of the paired differences; "
            "`tests.csv` has every test's standard deviation, MDE and p-values.", ""]


def congestion_section(rows: Sequence[Mapping]) -> list[str]:
    """Does the setting make the robots deal with each other? Contacts per episode, dynamic avoidance's share."""
    if not rows:
        return []
    head = ["setting", "method", "robot-robot contacts per evaluation episode", "dynamic avoidance drives",
            "final greedy completion", "training periods: timeouts / collisions"]
    table = []
    order = (PQA, RA, PAPER_PQA, PAPER_RA)
    settings = list(dict.fromkeys(setting_of(r) for r in rows))
    groups = sorted(((k, g) for k, g in group_by(rows, ["method", *SETTING]).items() if k[0] in order),
                    key=lambda kg: (settings.index(tuple(kg[0][1:])), order.index(kg[0][0])))
    for (method, *setting), grp in groups:
        ci = {k: stats.t_interval([g[k] for g in grp], bounds=(0.0, math.inf)) for k in CONGESTION}
        fin = stats.t_interval([g["final_completion"] for g in grp], bounds=(0.0, 1.0))
        share = ci["dynamic_share"]
        ends = [float(np.nanmean([g.get(k, math.nan) for g in grp])) for k in ("online_timeouts", "online_collisions")]
        table.append([panel_name(setting), shown(method), f"{_num(ci['robot_contacts_per_episode'][0])}",
                      f"{_num(100 * share[0], 2)} % of robot-steps" if np.isfinite(share[0]) else "n/a",
                      _num(fin[0]), f"{_pct(ends[0])} / {_pct(ends[1])}"])
    cap = ("Means over seeds at the final evaluation: contacts between robots per evaluation episode (all its "
           "robots together), and the share of robot-steps in which the coordinator handed control to dynamic "
           "avoidance (the learner's probe); last column: how the training robot-periods that did not reach their "
           "goal ended (shares of all training robot-periods), what separates the online completions.")
    return ["## Congestion: do the robots have to deal with each other?", "", *caption(cap),
            markdown_table(head, table), ""]
