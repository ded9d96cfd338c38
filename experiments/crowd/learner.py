"""The crowd study's sections about the layered learner itself: its variants against their base method,
what its diagnostics probe saw, and how phase one went.

* :func:`diagnostics_table` -- from the runs' ``diagnostics`` rows (:mod:`swarmpqa.learning.diagnostics`),
  one row per (method, setting, phase) at the *last* evaluation point, each number the mean over seeds:
  ``train`` the training steps since the previous evaluation (with the tables' state coverage and Q change),
  ``eval`` the final greedy evaluation (who drove, switches, which behaviour was driving when robots timed
  out or crashed);
* :func:`phase_one_table` -- per (method, setting, sub-task) of two-phase runs: periods, agent-steps, and
  the completion of the first and the last fifth of the periods;
* :func:`variants_section`, :func:`diagnostics_section`, :func:`phase_one_section` -- their prose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from experiments.crowd.metrics import SETTING, base_method, panel_name, setting_of
from experiments.crowd.tables import find_test
from experiments.tables import caption, group_by, markdown_table, nanmean
from swarmpqa.learning.config_sections import BEHAVIOURS


def diagnostics_table(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """See the module docstring; ``rows`` carry ``method`` and the setting columns."""
    out = []
    for (method, *setting, phase), grp in group_by(rows, ["method", *SETTING, "phase"]).items():
        last = max(r["point"] for r in grp)
        final = [r for r in grp if r["point"] == last]
        numbers = sorted({k for r in final for k, v in r.items()
                          if isinstance(v, (int, float)) and not isinstance(v, bool)} - {"point", "seed", "period",
                                                                                           "agent_steps", "n_agents",
                                                                                           "density"})
        row = {"method": method, **dict(zip(SETTING, setting)), "phase": phase, "point": last,
               "seeds": len(final), **{k: nanmean(r.get(k) for r in final) for k in numbers}}
        for k in numbers:
            if k.startswith("active_"):  # a behaviour that never drove in a seed drove 0 % of its steps
                row[k] = nanmean(r.get(k, 0.0) for r in final)
        for k in numbers:  # who drove at an outcome: pooled over the seeds' robots with that outcome
            outcome, sep, _ = k.partition("_under_")
            if sep:
                total = sum(r.get(f"{outcome}s", 0.0) for r in final)
                row[k] = sum(r.get(f"{outcome}s", 0.0) * r.get(k, 0.0) for r in final) / total if total else math.nan
        out.append(row)
    return out


def phase_one_table(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """See the module docstring; ``rows`` carry ``method``, the setting columns and ``seed``."""
    out = []
    for (method, *setting, task), grp in group_by(rows, ["method", *SETTING, "subtask"]).items():
        periods = max(r["period"] for r in grp) + 1
        fifth = max(1, periods // 5)
        first = [r["completion"] for r in grp if r["period"] < fifth]
        last = [r["completion"] for r in grp if r["period"] >= periods - fifth]
        out.append({"method": method, **dict(zip(SETTING, setting)), "subtask": task, "periods": periods,
                    "agent_steps": sum(r["agent_steps"] for r in grp) / len({r["seed"] for r in grp}),
                    "completion_first": nanmean(first), "completion_last": nanmean(last)})
    return out


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.0f} %"


def variants_section(tests: Sequence[Mapping], methods: Sequence[str], settings: Sequence[tuple],
                     sentence) -> list[str]:
    """Each learner variant against its base method (paired over seeds), completion and learning speed."""
    variants = [m for m in methods if base_method(m) != m and base_method(m) in methods]
    if not variants:
        return []
    lines = ["## Learner variants against their base method", "",
             "`+two_phase`: the paper's two phases (each behaviour first in its own sub-task world, then the "
             "coordinator on the full task; `(frozen)`: the behaviours stop learning in phase two); `[k=v]`: a "
             "config override of the layered learner (an ablation arm). Each is paired with the same strategy's "
             "default arm on the same seeds, maps and tasks.", ""]
    for s in settings:
        for m in variants:
            for metric in ("completion", "periods_to_target", "train_completion"):
                t = find_test(tests, s, m, base_method(m), metric)
                if t:
                    lines.append(f"- {panel_name(s)}: {sentence(t, metric, m, base_method(m))}.")
    return lines + [""]


def diagnostics_section(table: Sequence[Mapping[str, Any]]) -> list[str]:
    """Who drove, how often the coordinator switched, who drove when robots timed out or crashed."""
    if not table:
        return []
    lines = ["## What the layered learner did (diagnostics probe)", "",
             "Measured by the learner's probe at the last evaluation point, means over seeds. *Driving*: share "
             "of robot-steps each behaviour drove; *switches*: changes of the driving behaviour per robot-step; "
             "*timeouts under*/*crashes under*: which behaviour drove at the last step of the robots that timed "
             "out / crashed. Training rows cover the periods since the previous evaluation; *coverage* is the "
             "share of a behaviour's states ever visited, *Q change* the mean absolute change of the visited "
             "Q-values over those periods (small: converged).", ""]
    head = ["method", "setting", "phase", "driving static / dynamic / goal", "switches", "timeouts",
            "timeouts under static / dynamic / goal", "crashes", "crashes under static / dynamic / goal",
            "coverage static / dynamic / goal", "Q change"]
    def shares(r: Mapping[str, Any], prefix: str, count: float = 1.0) -> str:
        # a behaviour that never drove has share 0; with nothing to share out there is no share at all
        return " / ".join(_pct(r.get(f"{prefix}{b}", 0.0) if count else math.nan) for b in BEHAVIOURS)

    rows = []
    for r in table:
        cov = " / ".join(_pct(r.get(f"coverage_{b}", math.nan)) for b in BEHAVIOURS) if r["phase"] == "train" else ""
        q = f"{r['q_change']:.3g}" if r["phase"] == "train" and math.isfinite(r.get("q_change", math.nan)) else ""
        timeouts, crashes = r.get("timeouts", 0.0), r.get("collisions", 0.0)
        rows.append([r["method"], panel_name(setting_of(r)), r["phase"], shares(r, "active_"),
                     f"{r.get('switches_per_step', math.nan):.3f}", f"{timeouts:.1f}",
                     shares(r, "timeout_under_", timeouts), f"{crashes:.1f}",
                     shares(r, "collision_under_", crashes), cov, q])
    cap = caption("Per method, setting and phase: means over seeds at the last evaluation point; shares of "
                  "outcomes pooled over the seeds' robots with that outcome.")
    return lines + [*cap, markdown_table(head, rows), ""]


def phase_one_section(table: Sequence[Mapping[str, Any]]) -> list[str]:
    """How each sub-task of phase one went: completion of its first and last fifth of periods."""
    if not table:
        return []
    lines = ["## Phase one of two-phase training", "",
             "Each behaviour trained in its own sub-task world before the full task: `goal` an open field with "
             "the run's robots, `static` one robot among obstacles of the run's density (a new map each period), "
             "`dynamic` the run's robots swapping places across an obstacle-free ring. Completion over the first "
             "and the last fifth of the sub-task's periods, means over seeds.", ""]
    head = ["method", "setting", "sub-task", "periods", "agent-steps", "completion first fifth",
            "completion last fifth"]
    rows = [[r["method"], panel_name(setting_of(r)), r["subtask"], r["periods"], f"{r['agent_steps']:.0f}",
             _pct(r["completion_first"]), _pct(r["completion_last"])] for r in table]
    cap = caption("Per method, setting and sub-task: agent-steps the mean over seeds; completion the mean over "
                  "seeds and periods of the first / last fifth.")
    return lines + [*cap, markdown_table(head, rows), ""]

