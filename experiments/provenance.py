"""Provenance of a run directory: package versions, the code revision, ``config.json``, reuse notes."""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from experiments.files import atomic_write_json
from experiments.runner import spec_dict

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


def recorded_specs(config: Mapping[str, Any], make_specs: Callable[[argparse.Namespace], list]) -> list[dict]:
    """The run specs (as dicts) a run directory's ``config.json`` records, after checking that its recorded
    arguments, given to the study's ``make_specs``, still mean exactly these runs (``ValueError`` naming the
    first difference otherwise)."""
    recorded = [r["spec"] for r in config["runs"]]
    again = [spec_dict(s) for s in make_specs(argparse.Namespace(**config["args"]))]
    if again != recorded:
        where = next((i for i, (a, b) in enumerate(zip(again, recorded)) if a != b), min(len(again), len(recorded)))
        raise ValueError(f"config.json: its arguments now mean other runs than it records (first difference at "
                         f"run {where}: {again[where] if where < len(again) else None} now, "
                         f"{recorded[where] if where < len(recorded) else None} recorded)")
    return recorded
