"""Statistics and provenance for the experiment reports.

* :func:`mean_ci` -- mean and a t-distribution confidence interval over independent units (seeds).
* :func:`compare` -- does group ``a`` differ from group ``b``: Welch's t-test, the Mann-Whitney U test,
  and, where the units pair up (same seeds and maps), the paired t-test and Wilcoxon signed-rank test.
* :func:`group_by`, :func:`nanmean` -- the small tidy-table helpers the summaries are built from.
* :func:`write_config` -- ``config.json`` with the arguments, seeds, package versions and git revision.
* :func:`markdown_table` -- a GitHub-flavoured table for ``summary.md`` and the terminal.
"""

from __future__ import annotations

import math
import os
import platform
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from experiments.runner import atomic_write_json

PACKAGES = ("swarmpqa", "numpy", "scipy", "gymnasium", "pettingzoo", "pymunk", "matplotlib", "pillow", "tqdm",
            "ray", "torch", "pyrvo")


# ---------------------------------------------------------------------------------------- statistics
def mean_ci(values: Iterable[float], level: float = 0.95) -> tuple[float, float, float, int]:
    """``(mean, low, high, n)`` of the finite ``values``; the interval is Student-t over the ``n`` units.

    With one unit the interval is ``(mean, mean)`` widened to NaN bounds; with none everything is NaN.
    """
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], float)
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(x.mean())
    if n == 1:
        return m, math.nan, math.nan, 1
    sem = float(x.std(ddof=1) / math.sqrt(n))
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * sem)
    return m, m - half, m + half, n


def compare(a: Sequence[float], b: Sequence[float], paired: bool = False) -> dict[str, float]:
    """Tests of ``mean(a) != mean(b)`` (two-sided) over independent units.

    Returns ``diff`` (mean a - mean b), its 95 % CI ``diff_lo``/``diff_hi`` (paired or Welch), ``welch_p``,
    ``mannwhitney_p`` and, when ``paired`` (``a[i]`` and ``b[i]`` share seed and map), ``paired_p`` and
    ``wilcoxon_p``. A test that cannot be computed (too few units, zero variance) gives NaN.
    """
    from scipy import stats

    a_ = np.asarray(a, float)
    b_ = np.asarray(b, float)
    if paired:
        if len(a_) != len(b_):
            raise ValueError(f"paired comparison needs equal lengths, got {len(a_)} and {len(b_)}")
        keep = np.isfinite(a_) & np.isfinite(b_)
        a_, b_ = a_[keep], b_[keep]
    else:
        a_, b_ = a_[np.isfinite(a_)], b_[np.isfinite(b_)]
    out = {"n_a": float(len(a_)), "n_b": float(len(b_)), "diff": math.nan, "diff_lo": math.nan,
           "diff_hi": math.nan, "welch_p": math.nan, "mannwhitney_p": math.nan}
    if len(a_) == 0 or len(b_) == 0:
        return out
    out["diff"] = float(a_.mean() - b_.mean())
    if len(a_) >= 2 and len(b_) >= 2:
        va, vb = a_.var(ddof=1) / len(a_), b_.var(ddof=1) / len(b_)
        se = math.sqrt(va + vb)
        if se > 0:
            dof = (va + vb) ** 2 / (va**2 / (len(a_) - 1) + vb**2 / (len(b_) - 1))
            half = float(stats.t.ppf(0.975, dof) * se)
            out["diff_lo"], out["diff_hi"] = out["diff"] - half, out["diff"] + half
            out["welch_p"] = float(stats.ttest_ind(a_, b_, equal_var=False).pvalue)
        elif out["diff"] != 0:
            out["welch_p"] = 0.0
            out["diff_lo"] = out["diff_hi"] = out["diff"]
        else:
            out["welch_p"] = 1.0
            out["diff_lo"] = out["diff_hi"] = 0.0
    if len(a_) + len(b_) >= 3 and not (np.all(a_ == a_[0]) and np.all(b_ == a_[0])):
        out["mannwhitney_p"] = float(stats.mannwhitneyu(a_, b_, alternative="two-sided").pvalue)
    if paired:
        out.update(_paired_tests(a_, b_))
    return out


def _paired_tests(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    from scipy import stats

    d = a - b
    res = {"paired_p": math.nan, "wilcoxon_p": math.nan}
    if len(d) < 2:
        return res
    sd = d.std(ddof=1)
    if sd > 0:
        res["paired_p"] = float(stats.ttest_rel(a, b).pvalue)
        half = float(stats.t.ppf(0.975, len(d) - 1) * sd / math.sqrt(len(d)))
        res["diff_lo"], res["diff_hi"] = float(d.mean()) - half, float(d.mean()) + half
    else:
        res["paired_p"] = 1.0 if d.mean() == 0 else 0.0
        res["diff_lo"] = res["diff_hi"] = float(d.mean())
    if np.any(d != 0):
        res["wilcoxon_p"] = float(stats.wilcoxon(a, b).pvalue)
    else:
        res["wilcoxon_p"] = 1.0
    return res


def verdict(test: Mapping[str, float], alpha: float = 0.05) -> str:
    """A plain-words reading of :func:`compare`'s result: which group is larger, and whether significantly.

    Uses the paired t-test where present, else Welch's test.
    """
    p = test.get("paired_p", math.nan)
    if not np.isfinite(p):
        p = test.get("welch_p", math.nan)
    diff = test.get("diff", math.nan)
    if not np.isfinite(diff):
        return "not testable (no data)"
    if not np.isfinite(p):
        return f"difference {diff:+.3g} (too few units to test)"
    side = "higher" if diff > 0 else "lower" if diff < 0 else "equal"
    sig = "significant" if p < alpha else "not significant"
    return f"{side} by {abs(diff):.3g} ({sig}, p = {p:.2g})"


# ---------------------------------------------------------------------------------------- tidy helpers
def group_by(rows: Iterable[Mapping[str, Any]], keys: Sequence[str]) -> dict[tuple, list[Mapping[str, Any]]]:
    """Rows grouped by the tuple of their ``keys`` values, groups in first-seen order."""
    out: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        out.setdefault(tuple(row[k] for k in keys), []).append(row)
    return out


def nanmean(xs: Iterable[float]) -> float:
    """Mean of the finite values, NaN when there are none (no warning)."""
    arr = np.asarray([x for x in xs if x is not None and np.isfinite(x)], float)
    return float(arr.mean()) if arr.size else math.nan


def fmt_ci(m: float, lo: float, hi: float, digits: int = 3) -> str:
    """``"12.3 [10.1, 14.5]"``; a missing bound prints as ``"12.3 [n/a]"``."""
    if not np.isfinite(m):
        return "n/a"
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return f"{m:.{digits}g} [n/a]"
    return f"{m:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def fmt_metric(row: Mapping[str, Any], metric: str, digits: int = 3) -> str:
    """:func:`fmt_ci` of ``row[metric]`` with its ``_lo``/``_hi`` bounds (a results-table row)."""
    return fmt_ci(row[metric], row[f"{metric}_lo"], row[f"{metric}_hi"], digits)


def fmt_diff(test: Mapping[str, Any], digits: int = 3) -> str:
    """:func:`fmt_ci` of a :func:`compare` result's difference and its CI (``n/a`` where missing)."""
    return fmt_ci(test.get("diff", math.nan), test.get("diff_lo", math.nan), test.get("diff_hi", math.nan),
                  digits)


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured markdown table."""
    lines = ["| " + " | ".join(str(h) for h in headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------- provenance
def package_versions(names: Sequence[str] = PACKAGES) -> dict[str, str | None]:
    """Installed versions of ``names`` (``None`` where not installed), plus Python and the platform."""
    out: dict[str, str | None] = {"python": sys.version.split()[0], "platform": platform.platform()}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = None
    return out


def _git_dir(start: Path) -> Path | None:
    """The git directory of the repository holding ``start`` (a ``.git`` folder, or a worktree's pointer file)."""
    for folder in (start, *start.parents):
        dot = folder / ".git"
        if dot.is_dir():
            return dot
        if dot.is_file():
            text = dot.read_text(encoding="utf-8", errors="replace").strip()
            if text.startswith("gitdir:"):
                path = Path(text[len("gitdir:"):].strip())
                return path if path.is_absolute() else (folder / path).resolve()
    return None


def _head_commit(git_dir: Path) -> str | None:
    """The commit HEAD names, read from the files (``HEAD``, the ref, ``packed-refs``): no git process, no lock."""
    head = (git_dir / "HEAD").read_text(encoding="utf-8").strip()
    if not head.startswith("ref:"):
        return head or None
    ref = head[len("ref:"):].strip()
    common = git_dir
    if (git_dir / "commondir").is_file():  # a linked worktree keeps its refs in the main repository
        common = (git_dir / (git_dir / "commondir").read_text(encoding="utf-8").strip()).resolve()
    for where in (git_dir / ref, common / ref):
        if where.is_file():
            return where.read_text(encoding="utf-8").strip() or None
    packed = common / "packed-refs"
    if packed.is_file():
        for line in packed.read_text(encoding="utf-8").splitlines():
            sha, _, name = line.partition(" ")
            if name.strip() == ref:
                return sha
    return None


def git_revision(cwd: str | Path | None = None) -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the repository holding ``cwd`` (or this file).

    Takes no lock in the repository (runs may start while someone commits): the commit is read from
    the files, and "dirty" (tracked files differ from HEAD) comes from ``git --no-optional-locks diff``,
    which, unlike ``git status``, never rewrites the index.
    """
    where = Path(cwd).resolve() if cwd else Path(__file__).resolve().parent
    try:
        git_dir = _git_dir(where)
        sha = _head_commit(git_dir) if git_dir is not None else None
    except OSError:
        sha = None
    if sha is None:
        return {"commit": None, "dirty": None}
    try:
        rc = subprocess.run(["git", "--no-optional-locks", "diff", "--quiet", "HEAD", "--"], cwd=where,
                            capture_output=True, timeout=10, env={**os.environ, "GIT_OPTIONAL_LOCKS": "0"}).returncode
    except (OSError, subprocess.SubprocessError):
        rc = None
    return {"commit": sha, "dirty": {0: False, 1: True}.get(rc)}


def code_revisions(records: Iterable[Mapping[str, Any]]) -> list[str]:
    """The distinct git commits (``provenance.git``) the records were made with, in first-seen order."""
    revs = [str((r.get("provenance") or {}).get("git")) for r in records]
    return list(dict.fromkeys(revs))


def revision_note(records: Sequence[Mapping[str, Any]]) -> str:
    """A warning sentence when resumed runs mix code revisions, else an empty string."""
    revs = code_revisions(records)
    if len(revs) <= 1:
        return ""
    return (f"**Note:** these {len(records)} runs were made by {len(revs)} code revisions "
            f"({', '.join(r[:10] for r in revs)}): runs resumed across a code change; rerun with a fresh --out "
            "for results of one revision.")


def write_config(out_dir: str | Path, experiment: str, args: Mapping[str, Any], **extra: Any) -> Path:
    """Write ``<out>/config.json``: experiment, arguments, extras (env config, seeds, runs), provenance."""
    data = {"experiment": experiment, "args": dict(args), **extra, "packages": package_versions(),
            "git": git_revision(), "argv": sys.argv}
    return atomic_write_json(Path(out_dir) / "config.json", data)
