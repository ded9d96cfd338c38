"""The experiments import one way: no module imports, directly or through others, a module that imports
it (lazy imports inside functions count too), and each study's modules import no other study's (the
leaderboard is the crowd study on a fixed suite: it builds on the crowd study and on nothing of the paper's)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "experiments"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                deps.add(node.module)
                deps |= {f"{node.module}.{a.name}" for a in node.names}
        graph[name] = {d for d in deps if d in modules and d != name}
    return graph


def test_no_import_cycles():
    graph = _graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            assert state.get(d) != 1, f"import cycle: {' -> '.join(stack[stack.index(d):] + [d])}"
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_studies_are_independent_and_shared_layers_import_no_study():
    graph = _graph()
    for m, deps in graph.items():
        for study, other in (("experiments.crowd", "experiments.paper"), ("experiments.paper", "experiments.crowd")):
            if m.startswith(study):
                assert not any(d.startswith(other) for d in deps), (m, deps)
        if m == "experiments.leaderboard":
            assert not any(d.startswith("experiments.paper") for d in deps), (m, deps)
        elif m.count(".") == 1 and m not in ("experiments.crowd", "experiments.paper"):
            assert not any(d.startswith(("experiments.crowd", "experiments.paper")) for d in deps), (m, deps)
