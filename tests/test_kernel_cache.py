"""numba's caches follow the kernels' sources: a kernel whose callee changed in another module compiles afresh
instead of running the callee's old code from its cache."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from swarmpqa import _kernel_cache


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))


def _project(root: Path, value: int) -> None:
    """A two-module project: ``caller.g`` (cached) calls ``callee.f`` (cached) in another module."""
    _write(root / "swarmpqa" / "__init__.py", "")
    _write(root / "swarmpqa" / "callee.py", f"""
        from numba import njit

        @njit(cache=True)
        def f():
            return {value}
        """)
    _write(root / "swarmpqa" / "caller.py", """
        from numba import njit

        from swarmpqa import callee

        @njit(cache=True)
        def g():
            return callee.f()
        """)


def _run(root: Path) -> int:
    out = subprocess.run([sys.executable, "-c", "from swarmpqa import caller; print(caller.g())"], cwd=root,
                         env=dict(os.environ, PYTHONPATH=str(root)), capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return int(out.stdout)


def _edit_callee(root: Path, value: int) -> None:
    """Change the callee only (the caller's source stays byte for byte what its cache was compiled from)."""
    path = root / "swarmpqa" / "callee.py"
    path.write_text(path.read_text().replace(f"return {value - 1}", f"return {value}"))
    st = path.stat()
    os.utime(path, (st.st_atime + 10, st.st_mtime + 10))  # a clearly newer file, whatever the clock's grain


def test_a_changed_callee_reaches_its_cached_caller_only_with_the_refresh(tmp_path):
    stale, fresh = tmp_path / "stale", tmp_path / "fresh"
    for root in (stale, fresh):
        _project(root, 1)
        assert _run(root) == 1  # both kernels compiled and cached
        _edit_callee(root, 2)
    assert _run(stale) == 1  # numba alone: the caller's cache still holds the old callee
    assert _kernel_cache.refresh(fresh)  # the kernel sources changed: the caches go
    assert _run(fresh) == 2


def test_refresh_removes_caches_only_when_kernel_sources_change(tmp_path):
    _project(tmp_path, 1)
    _write(tmp_path / "swarmpqa" / "notes.py", "X = 1\n")  # no kernel, imported by none
    _write(tmp_path / "swarmpqa" / "codes.py", "HIT = 1\n")
    _write(tmp_path / "swarmpqa" / "reader.py", "from numba import njit\nfrom swarmpqa.codes import HIT\n\n"
                                                "@njit\ndef h():\n    return HIT\n")
    cache = tmp_path / "swarmpqa" / "__pycache__"
    cache.mkdir()

    def fake_caches():
        for name in ("caller.g-1.py311.nbi", "caller.g-1.py311.1.nbc"):
            (cache / name).write_bytes(b"x")

    fake_caches()
    assert _kernel_cache.refresh(tmp_path)  # no stamp yet
    assert not list(cache.glob("*.nb[ic]")) and (cache / _kernel_cache.STAMP).is_file()
    fake_caches()
    assert not _kernel_cache.refresh(tmp_path)  # nothing changed
    (tmp_path / "swarmpqa" / "notes.py").write_text("X = 2\n")
    assert not _kernel_cache.refresh(tmp_path)  # not a kernel source
    assert len(list(cache.glob("*.nb[ic]"))) == 2
    (tmp_path / "swarmpqa" / "codes.py").write_text("HIT = 2\n")  # a constant a kernel reads
    assert _kernel_cache.refresh(tmp_path)
    assert not list(cache.glob("*.nb[ic]"))


def test_the_project_kernel_sources_cover_the_kernels_and_their_constants():
    root = Path(_kernel_cache.__file__).resolve().parents[1]
    names = {p.relative_to(root).as_posix() for p in _kernel_cache.kernel_sources(root)}
    assert {"swarmpqa/_fused_step.py", "swarmpqa/_kernels.py", "swarmpqa/codes.py", "swarmpqa/world/_solver.py",
            "swarmpqa/learning/_select_kernels.py", "experiments/_flight_kernels.py"} <= names
    assert "swarmpqa/env.py" not in names  # a module no kernel imports
