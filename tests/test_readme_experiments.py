"""Every ``python -m experiments.<study>`` command of the README's Experiments section parses, and runs to
the end on a smoke budget (``--quick`` and, unless the command names its settings, one density appended:
the README's own flags stay as given)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Experiments", 1)[1].split("\n## ", 1)[0]
    out = []
    for line in section.splitlines():
        m = re.match(r"\s*python -m (experiments\.(crowd|paper))\b(.*)", line)
        if m:
            out.append([m.group(1), *shlex.split(m.group(3).split("#", 1)[0])])
    return out


COMMANDS = _commands()


def test_the_readme_lists_both_studies():
    assert {c[0] for c in COMMANDS} == {"experiments.crowd", "experiments.paper"} and len(COMMANDS) >= 5


@pytest.mark.parametrize("cmd", COMMANDS, ids=[" ".join(c) for c in COMMANDS])
def test_readme_command_parses(cmd):
    if cmd[0] == "experiments.crowd":
        from experiments.crowd.args import make_specs, parse_args
    else:
        from experiments.paper.args import make_specs, parse_args
    assert make_specs(parse_args(cmd[1:]))


@pytest.mark.slow
@pytest.mark.parametrize("cmd", COMMANDS, ids=[" ".join(c) for c in COMMANDS])
def test_readme_command_runs_on_a_smoke_budget(cmd, tmp_path):
    if "ray" in cmd:
        pytest.importorskip("ray")
    if any("orca" in c for c in cmd):
        pytest.importorskip("pyrvo")
    for name, module in (("dqn", "torch"), ("mappo", "torchrl"), ("sb3_ppo", "stable_baselines3")):
        if any(name in c for c in cmd):
            pytest.importorskip(module)
    extra = ["--quick", *([] if "--settings" in cmd else ["--densities", "0.1"]), "--no-progress", "--workers", "2"]
    if "--train-steps" in cmd:  # a long deep-MARL budget: later flags win, so the smoke run stays small
        extra += ["--train-steps", "300", "--eval-every-steps", "150", "--seeds", "1", "--eval-episodes", "1"]
    if cmd[0] == "experiments.crowd":
        extra += ["--no-gif"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-m", *cmd, *extra], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    warnings = [ln for ln in res.stderr.splitlines() if "Warning" in ln]
    assert not warnings, "\n".join(warnings)  # a README command prints no library warnings
    made = [p for p in (tmp_path / "runs").iterdir() if not p.is_symlink()]
    assert len(made) == 1 and (made[0] / "summary.md").exists()
