"""Provenance of a run directory: package versions, the code revision, ``config.json``, reuse notes."""

from __future__ import annotations

import platform
import subprocess
import sys
from collections.abc import Collection, Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from experiments.runner import atomic_write_json

PACKAGES = ("swarmpqa", "numpy", "scipy", "gymnasium", "pettingzoo", "pymunk", "numba", "matplotlib", "pillow",
            "tqdm", "ray", "torch", "pyrvo")


def package_versions(names: Sequence[str] = PACKAGES) -> dict[str, str | None]:
    """Installed versions of ``names`` (``None`` where not installed), plus Python and the platform."""
    out: dict[str, str | None] = {"python": sys.version.split()[0], "platform": platform.platform()}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = None
    return out


def git_revision(cwd: str | Path | None = None) -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the repository holding ``cwd`` (or this file)."""
    where = Path(cwd) if cwd else Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=where,
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip() != ""
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": sha, "dirty": dirty}


def code_revisions(records: Iterable[Mapping[str, Any]]) -> list[str]:
    """The distinct git commits (``provenance.git``) the records were made with, in first-seen order."""
    revs = [str((r.get("provenance") or {}).get("git")) for r in records]
    return list(dict.fromkeys(revs))


def reuse_note(records: Sequence[Mapping[str, Any]], reused_keys: Collection[str]) -> str:
    """A sentence saying how many runs were reused from an earlier invocation (and which code revisions
    made them), with a warning when the runs mix code revisions."""
    reused = [r for r in records if r["key"] in reused_keys]
    revs = code_revisions(records)
    if reused:
        head = (f"{len(reused)} of {len(records)} runs were reused from an earlier invocation on this directory "
                f"(made by revision {', '.join(r[:10] for r in code_revisions(reused))}); "
                f"{len(records) - len(reused)} ran now.")
    else:
        head = f"All {len(records)} runs ran in this invocation (revision {', '.join(r[:10] for r in revs)})."
    if len(revs) > 1:
        head += (f" **Note:** the runs were made by {len(revs)} code revisions: results mix code versions; "
                 "start a new run directory for results of one revision.")
    return head


def write_config(out_dir: str | Path, experiment: str, args: Mapping[str, Any], **extra: Any) -> Path:
    """Write ``<out>/config.json``: experiment, arguments, extras (env config, seeds, runs), provenance."""
    data = {"experiment": experiment, "args": dict(args), **extra, "packages": package_versions(),
            "git": git_revision(), "argv": sys.argv}
    return atomic_write_json(Path(out_dir) / "config.json", data)
