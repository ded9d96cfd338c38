"""The code's shape rules, checked on the source: no function outside the compiled kernels is longer
than 60 lines, and no compiled kernel takes more than 12 arguments (constants travel as records).

A long function is where a reader gets lost and a change breaks something far away; a kernel with many
positional arguments is where two arguments get swapped silently. These rules keep both in check as the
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
