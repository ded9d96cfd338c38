"""Run directories: a new one per invocation, resumed only for the same configuration, one driver at a time.

* Without ``--out`` every invocation writes a new directory ``runs/<experiment>-<hash>-<time>`` under the
  working directory, ``<hash>`` the first 8 hex digits of a hash of the arguments that decide the results
  (the *identity*; flags such as ``--workers`` are not part of it) and ``<time>`` the start time; the link
  ``runs/<experiment>-latest`` points at the newest. Nothing an earlier invocation wrote is overwritten.
* ``--out DIR`` writes into ``DIR``: a new or empty directory starts a run there; a run directory of the
  same experiment and identity is resumed (finished runs are kept); anything else (another configuration,
  another experiment, a directory that is no run directory, a file) stops with a :class:`RunDirError`
  that says why and what to do.
* :class:`RunDirLock` (an exclusive ``flock`` on ``DIR/.lock``, released by the kernel when the process
  ends, however it ends) stops a second driver on the same directory.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from experiments.files import atomic_write_json, json_ready

IDENTITY_FILE = "identity.json"
LOCK_FILE = ".lock"


class RunDirError(ValueError):
    """A run directory that cannot be used for this invocation (the message says why)."""


def identity_hash(experiment: str, identity: Mapping[str, Any]) -> str:
    """8 hex digits of a SHA-256 of the experiment and its identity arguments."""
    text = json.dumps({"experiment": experiment, "args": json_ready(dict(identity))}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def _identity_record(experiment: str, identity: Mapping[str, Any]) -> dict[str, Any]:
    return {"experiment": experiment, "hash": identity_hash(experiment, identity), "args": json_ready(dict(identity)),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S")}


def _differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    keys = sorted(set(old) | set(new))
    diff = [f"--{k.replace('_', '-')} {old.get(k)!r} there, {new.get(k)!r} now" for k in keys
            if old.get(k) != new.get(k)]
    return "; ".join(diff) or "the arguments are equal but the stored hash differs"


def _update_latest(root: Path, experiment: str, target: Path) -> None:
    link = root / f"{experiment}-latest"
    tmp = root / f".{experiment}-latest.{os.getpid()}"
    try:
        if tmp.is_symlink():
            tmp.unlink()
        tmp.symlink_to(target.name, target_is_directory=True)
        os.replace(tmp, link)
    except OSError:  # pragma: no cover - file systems without symlinks keep no link
        if tmp.is_symlink():
            tmp.unlink()


def _mkdir(path: Path, what: str) -> None:
    """``path.mkdir(parents=True, exist_ok=True)``, an OS error becoming a :class:`RunDirError` naming it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunDirError(f"{what} {path} cannot be created ({err.strerror or err}): give a directory this user "
                          "can write") from None


def _new_dir(root: Path, experiment: str, identity: Mapping[str, Any]) -> Path:
    _mkdir(root, "the run root")
    stem = f"{experiment}-{identity_hash(experiment, identity)}-{time.strftime('%Y%m%d-%H%M%S')}"
    for i in range(1, 1000):
        path = root / (stem if i == 1 else f"{stem}-{i}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as err:
            raise RunDirError(f"the run directory {path} cannot be created ({err.strerror or err}): give --out "
                              "a directory this user can write") from None
        return path
    raise RunDirError(f"could not create a new run directory {stem} under {root}")  # pragma: no cover


def _check(path: Path, experiment: str, identity: Mapping[str, Any]) -> bool:
    """Whether ``path`` (locked by us) resumes an earlier run; records the identity of a new one."""
    rec_path = path / IDENTITY_FILE
    if not any(p.name != LOCK_FILE for p in path.iterdir()):
        atomic_write_json(rec_path, _identity_record(experiment, identity))
        return False
    try:
        old = json.loads(rec_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise RunDirError(f"--out {path} is not empty and holds no readable {IDENTITY_FILE}, so it is no run "
                          "directory of this project: give a new or empty directory") from None
    if old.get("experiment") != experiment:
        raise RunDirError(f"--out {path} holds a {old.get('experiment')!r} run, not {experiment!r}: give another "
                          "directory")
    if old.get("hash") != identity_hash(experiment, identity):
        diff = _differences(old.get("args", {}), json_ready(dict(identity)))
        raise RunDirError(f"--out {path} holds another configuration ({diff}); it is resumed only with the same "
                          "arguments: repeat them, give a new --out, or leave --out out for a new run directory")
    return True


@contextmanager
def run_directory(out: str | Path | None, experiment: str, identity: Mapping[str, Any],
                  root: str | Path | None = None) -> Iterator[tuple[Path, bool]]:
    """``with run_directory(args.out, "crowd", identity) as (path, resumed):`` the locked run directory of
    this invocation and whether it resumes an earlier one (see the module docstring for the rules).

    ``out`` is ``--out`` (``None``: a new directory under ``root``, by default ``./runs``). Raises
    :class:`RunDirError` where ``out`` cannot be used or another driver holds it.
    """
    if out is None:
        base = (Path.cwd() / "runs" if root is None else Path(root)).expanduser().resolve()
        path = _new_dir(base, experiment, identity)
    else:
        path = Path(out).expanduser().resolve()
        if path.exists() and not path.is_dir():
            raise RunDirError(f"--out {path} is a file, not a directory: give a new or empty directory, or an "
                              "earlier run directory of the same configuration")
        _mkdir(path, "--out")
    with RunDirLock(path):
        resumed = _check(path, experiment, identity)
        if out is None:
            _update_latest(path.parent, experiment, path)
        yield path, resumed


class RunDirLock:
    """An exclusive lock on a run directory for the life of a driver (``with RunDirLock(path): ...``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path) / LOCK_FILE
        self._fd: int | None = None

    def __enter__(self) -> RunDirLock:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise RunDirError(f"cannot write the lock file {self.path} ({err.strerror or err}): give --out a "
                              "directory this user can write") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 64).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunDirError(f"another driver (pid {holder}) is writing {self.path.parent}; wait for it to finish, "
                              "or give another --out") from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
