"""The contract module: every code and name has one definition (``swarmpqa.codes``), the env speaks only
those, and the layers import one another only as the contract allows."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import swarmpqa
from swarmpqa import codes

ROOT = Path(__file__).resolve().parents[1]
CONTRACT_NAMES = {"OUTCOMES", "OUTCOME_CODES", "NO_OUTCOME", "PARTNER_NAMES", "ROBOT", "OBSTACLE", "WALL",
                  "HIT_NOTHING", "HIT_WALL", "HIT_OBSTACLE", "HIT_ROBOT", "HIT_KINDS", "OBS_PARTS", "INFO_KEYS",
                  "VECTOR_INFO_KEYS", "OUTCOME_GOAL", "OUTCOME_COLLISION", "OUTCOME_TIMEOUT"}


def _modules(*folders: str):
    for folder in folders:
        for path in (ROOT / folder).rglob("*.py"):
            yield path, ast.parse(path.read_text(encoding="utf-8"))


def _imports(tree: ast.AST) -> set[str]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
    return out


def test_codes_are_defined_only_in_the_contract_module():
    for path, tree in _modules("swarmpqa", "policies", "experiments"):
        if path.name == "codes.py":
            continue
        for node in tree.body:  # module-level assignments only
            targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(
                node, ast.AnnAssign) else []
            names = {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
            assert not names & CONTRACT_NAMES, f"{path.relative_to(ROOT)} defines {names & CONTRACT_NAMES}"


@pytest.mark.parametrize("folder, forbidden", [
    ("swarmpqa/world", ("swarmpqa._kernels", "swarmpqa.sensors")),  # the world reads no sensor
    ("swarmpqa/learning", ("swarmpqa.metrics",)),                    # the learner needs no metrics to read codes
    ("policies", ("swarmpqa.world",)),                               # nor the policies the physics
])
def test_layers_import_only_what_the_contract_allows(folder, forbidden):
    for path, tree in _modules(folder):
        bad = {m for m in _imports(tree) if m.startswith(forbidden)}
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def test_the_env_speaks_the_contract():
    env = swarmpqa.parallel_env(n_agents=4, obstacle_density=0.15, max_steps=40)
    assert tuple(env.obs_layout.split(np.zeros(env.obs_layout.size))) == codes.OBS_PARTS
    obs, infos = env.reset(seed=3)
    rng = np.random.default_rng(0)
    kinds, outcomes, partners = set(), set(), set()
    while env.agents:
        for o in obs.values():
            kinds |= set(env.obs_layout.split(o)["hit_kind"].astype(int).tolist())
        obs, _, _, _, infos = env.step({a: int(rng.integers(6)) for a in env.agents})
        for info in infos.values():
            assert set(info) <= set(codes.INFO_KEYS)
            outcomes.add(info["outcome"])
            partners |= {e["partner"] for e in info["events"]}
    assert kinds <= set(range(len(codes.HIT_KINDS))) and codes.HIT_OBSTACLE in kinds
    assert outcomes - {None} <= set(codes.OUTCOMES) and outcomes - {None}
    assert partners <= set(codes.PARTNER_NAMES.values())


def test_the_batched_env_speaks_the_contract():
    venv = swarmpqa.vector_env(3, 4, obstacle_density=0.15, max_steps=30, metrics=True)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(40):
        _, _, _, _, infos = venv.step(rng.integers(6, size=(3, 4)))
        assert set(infos) <= set(codes.VECTOR_INFO_KEYS)
        assert set(np.unique(infos["outcome"]).tolist()) <= {codes.NO_OUTCOME, *codes.OUTCOME_CODES.values()}
        assert set(np.unique(infos["partner"]).tolist()) <= {0, *codes.PARTNER_NAMES}
        assert infos["contacts"].shape[-1] == len(codes.PARTNER_NAMES)
        seen |= set(np.unique(infos["outcome"]).tolist())
    assert seen - {codes.NO_OUTCOME}
