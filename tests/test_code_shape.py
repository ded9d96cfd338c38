"""The code's shape rules, checked on the source: no function outside the compiled kernels is longer
than 60 lines, no compiled kernel takes more than 12 arguments (constants travel as records), and no two
modules of a package import each other, directly or round a loop (imports inside functions included).

A long function is where a reader gets lost and a change breaks something far away; a kernel with many
positional arguments is where two arguments get swapped silently; an import loop, hidden behind a lazy
import, is two modules that cannot be read or tested apart. These rules keep all three in check as the
code grows.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("swarmpqa", "policies", "experiments", "examples")
MAX_LINES = 60
MAX_KERNEL_ARGS = 12


def _functions():
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    kernel = any("njit" in ast.unparse(d) for d in node.decorator_list)
                    yield path.relative_to(ROOT), node, kernel


def test_the_scan_sees_the_code():
    names = {node.name for _, node, _ in _functions()}
    assert {"parallel_env", "cast", "build_parser"} <= names


@pytest.mark.parametrize("rule", ["lines", "kernel_args"])
def test_functions_keep_the_shape_rules(rule):
    bad = []
    for path, node, kernel in _functions():
        if rule == "lines" and not kernel:
            n = node.end_lineno - node.lineno + 1
            if n > MAX_LINES:
                bad.append(f"{path}:{node.lineno} {node.name} has {n} lines")
        if rule == "kernel_args" and kernel:
            a = node.args
            n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
            if n > MAX_KERNEL_ARGS:
                bad.append(f"{path}:{node.lineno} {node.name} takes {n} arguments")
    assert not bad, "\n".join(bad)


def _module_imports(package: str) -> dict[str, set[str]]:
    """Every module of ``package`` -> the package's modules it imports anywhere in its source."""
    paths = {}
    for path in (ROOT / package).rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        paths[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {}
    for name, path in paths.items():
        got = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                got |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in paths else node.module
                        for a in node.names}
            elif isinstance(node, ast.Import):
                got |= {a.name for a in node.names}
        graph[name] = {m for m in got if m in paths and m != name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import loop of ``graph`` (its modules in order), or None."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done

    def visit(v: str, path: list[str]) -> list[str] | None:
        state[v] = 1
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                return path[path.index(w):] + [w]
            if w not in state and (loop := visit(w, path + [w])):
                return loop
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state and (loop := visit(v, [v])):
            return loop
    return None


def test_the_import_scan_finds_a_loop():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
    graph = _module_imports("swarmpqa")
    assert "swarmpqa.learning.compiled" in graph["swarmpqa.learning.agent"]


def test_no_import_loops_in_the_package():
    for package in PACKAGES:
        assert _cycle(_module_imports(package)) is None, package
