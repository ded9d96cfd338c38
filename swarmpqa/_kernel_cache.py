"""numba's on-disk kernel caches kept in step with the sources they were compiled from.

numba checks a cached kernel against its own source file only. A kernel that calls a kernel of another
module (``after_physics`` calls the sonar's ``cast``) or reads another module's constant (the ``HIT_*``
codes) keeps running the old code from its cache when only that other module changed -- after an edit, a
``git pull`` or a reinstall over an old ``__pycache__`` -- and nothing says so: the results are the old
code's. :func:`refresh` guards against it: it hashes the sources of the project's modules that define kernels
and of the project modules those import (:func:`kernel_sources`), and when the digest differs from the one
stamped beside the caches it removes the project's cached kernels (``*.nbi``, ``*.nbc``), which then
compile afresh on their first call. Importing this module calls it; ``import swarmpqa`` imports it first, before
any kernel runs.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

PACKAGES = ("swarmpqa", "experiments", "policies")  # the project's packages that may hold kernels
STAMP = "kernel-sources.sha256"  # in swarmpqa/__pycache__
_KERNEL = re.compile(rb"@(njit|intrinsic|vectorize|guvectorize)\b")
_IMPORT = re.compile(rb"^\s*(?:from\s+([\w.]+)\s+import\s+([\w., ]+)|import\s+([\w.]+))", re.M)


def _module_file(root: Path, name: str) -> Path | None:
    """The source file of project module ``name`` under ``root`` (a package's ``__init__.py``), if any."""
    parts = name.split(".")
    if parts[0] not in PACKAGES:
        return None
    base = root.joinpath(*parts)
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(root: Path, source: bytes) -> set[Path]:
    """The project modules a source imports (``from a import b`` counts ``a`` and, if it is a module, ``a.b``)."""
    names: set[str] = set()
    for module, members, plain in _IMPORT.findall(source):
        if plain:
            names.add(plain.decode())
            continue
        base = module.decode()
        names.add(base)
        names.update(f"{base}.{m.split()[0]}" for m in members.decode().split(",") if m.strip())
    found = {_module_file(root, n) for n in names}
    return {p for p in found if p is not None}


def kernel_sources(root: Path) -> list[Path]:
    """The project's modules under ``root`` that define kernels (``@njit``, ``@intrinsic``, ...) and the
    project modules those import (their callees and constants; one level: a kernel can only call kernels and
    read constants)."""
    out: set[Path] = set()
    for pkg in PACKAGES:
        for path in (root / pkg).rglob("*.py") if (root / pkg).is_dir() else ():
            source = path.read_bytes()
            if _KERNEL.search(source):
                out.add(path)
                out.update(_imports(root, source))
    return sorted(out)


def digest(root: Path) -> str:
    """sha256 over the kernel sources' paths (relative to ``root``) and contents."""
    h = hashlib.sha256()
    for path in kernel_sources(root):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def refresh(root: Path | None = None) -> bool:
    """Remove the project's cached kernels under ``root`` (the folder that holds the ``swarmpqa`` package)
    when its kernel sources changed since the last stamp; returns whether it removed any. Unwritable folders
    are left as they are (numba then caches elsewhere or compiles in memory)."""
    root = Path(__file__).resolve().parents[1] if root is None else root
    stamp = root / "swarmpqa" / "__pycache__" / STAMP
    now = digest(root)
    try:
        if stamp.read_text() == now:
            return False
    except OSError:
        pass
    removed = False
    for pkg in PACKAGES:
        for cached in (root / pkg).glob("**/__pycache__/*.nb[ic]"):
            try:
                cached.unlink()
                removed = True
            except OSError:
                pass
    try:
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(now)
    except OSError:
        pass
    return removed


refresh()
