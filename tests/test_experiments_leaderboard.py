"""Tests of experiments.leaderboard: the suite it runs, how it ranks, and a smoke run of the README's command
with a policy registered by an installed package's entry point."""

from __future__ import annotations

import csv
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments import leaderboard as lb
from experiments import stats
from experiments.crowd import args as crowd_args
from swarmpqa import policy as registry

ROOT = Path(__file__).resolve().parents[1]


def test_the_suite_is_the_crowd_study_on_fixed_settings_and_held_out_seeds():
    args = lb.build_parser().parse_args(["--seeds", "3", "--mask", "shield"])
    parsed = crowd_args.parse_args(lb.crowd_argv(args, ["layered", "apf", "dqn"]))
    specs = crowd_args.make_specs(parsed)
    assert [tuple(s) for s in parsed.settings] == list(lb.SUITE)
    assert {s.seed for s in specs} == {lb.FIRST_SEED, lb.FIRST_SEED + 1, lb.FIRST_SEED + 2}
    assert {s.method for s in specs} == {"layered:pqa", "layered:ra", "apf", "dqn", "apf+shield", "dqn+shield"}
    # budgets per class: the crowd study's defaults
    assert {s.budget for s in specs if s.policy == "layered"} == {crowd_args.DEFAULT["budget"]}
    assert {s.train_steps for s in specs if s.policy == "dqn"} == {crowd_args.DEFAULT["train_steps"]}
    assert {(s.budget, s.train_steps) for s in specs if s.policy == "apf"} == {(0, 0)}
    # no default study meets these seeds
    assert min(s.seed for s in specs) >= crowd_args.DEFAULT["seeds"]


def test_available_policies_skip_aliases_and_name_what_is_missing():
    registry.register_policy("lb_needs_a_module", "no_such_module_anywhere:make")
    try:
        ok, missing = lb.available_policies()
        assert "layered" in ok and "apf" in ok and not lb.ALIASES & set(ok)
        assert "lb_needs_a_module" in missing and "no_such_module_anywhere" in missing["lb_needs_a_module"]
        with pytest.raises(SystemExit) as exc:
            lb.main(["--policy", "lb_needs_a_module", "--quick"])
        assert exc.value.code == 2
    finally:
        registry._REGISTRY.pop("lb_needs_a_module")


def _row(method, seed, setting, completion, collision=0.0):
    s, d, n = setting
    return {"method": method, "seed": seed, "scenario": s, "density": d, "n_agents": n, "completion": completion,
            "collision_rate": collision}


def test_ranking_orders_by_suite_completion_then_collisions_with_intervals_over_seeds():
    settings = [("random", 0.1, 8), ("doorway", 0.1, 16)]
    rows = []
    for seed, (a, b) in enumerate([(1.0, 0.5), (0.8, 0.6), (0.9, 0.7)]):
        rows += [_row("good", seed, settings[0], a), _row("good", seed, settings[1], b)]
        rows += [_row("tied_safe", seed, settings[0], 0.5), _row("tied_safe", seed, settings[1], 0.5, 0.1)]
        rows += [_row("tied_risky", seed, settings[0], 0.5, 0.4), _row("tied_risky", seed, settings[1], 0.5)]
    rows += [_row("partial", 0, settings[0], 1.0)]  # never flew the doorway: no suite value
    ranked = lb.ranking(rows, settings)
    assert [r["method"] for r in ranked] == ["good", "tied_safe", "tied_risky", "partial"]
    good = ranked[0]
    m, lo, hi, n = stats.t_interval([0.75, 0.7, 0.8], bounds=(0.0, 1.0))
    got = (good["completion"], good["completion_lo"], good["completion_hi"], good["seeds"])
    assert got == pytest.approx((m, lo, hi, n))
    assert good["per_setting"][settings[1]][0] == pytest.approx(0.6)
    assert ranked[1]["collision_rate"] == pytest.approx(0.05) and ranked[2]["collision_rate"] == pytest.approx(0.2)
    assert np.isnan(ranked[3]["completion"])


def test_policy_classes():
    args = crowd_args.parse_args(lb.crowd_argv(lb.build_parser().parse_args([]), ["layered", "apf", "orca"]))
    assert lb.policy_class("layered:pqa", args) == ("tabular learner", "8,192 agent-steps")
    assert lb.policy_class("dqn+shield", args) == ("deep, trained in the run", "30,000 agent-steps")
    assert lb.policy_class("orca", args) == ("fixed, privileged", "none")
    assert lb.policy_class("apf+shield", args) == ("fixed", "none")


USER_POLICY = '''
from policies.random import make as _random


def make(env, seed=None, **options):
    """A user's policy, registered by its package's entry point: here the random policy under a new name."""
    return _random(env, seed=seed, **options)
'''


def _readme_commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return [shlex.split(m.group(1).split("#", 1)[0]) for m in
            re.finditer(r"^\s*python -m experiments\.leaderboard\b(.*)$", text, flags=re.M)]


def _table(text: str, heading: str) -> list[dict[str, str]]:
    block = text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
    lines = [ln for ln in block.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    return [dict(zip(head, (c.strip() for c in ln.strip("|").split("|")))) for ln in lines[2:]]


@pytest.mark.slow
def test_the_readme_leaderboard_ranks_every_registered_policy_and_a_users(tmp_path, browser_check):
    commands = _readme_commands()
    assert commands, "the README shows the leaderboard's command"
    site = tmp_path / "site"
    (site / "lb_user_pkg").mkdir(parents=True)
    (site / "lb_user_pkg" / "__init__.py").write_text(USER_POLICY, encoding="utf-8")
    dist = site / "lb_user_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: lb-user-pkg\nVersion: 0.1\n", encoding="utf-8")
    (dist / "entry_points.txt").write_text("[swarmpqa.policies]\nlb_user = lb_user_pkg:make\n", encoding="utf-8")
    env = {**os.environ, "OMP_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(site), str(ROOT), os.environ.get("PYTHONPATH", "")])}
    for i, cmd in enumerate(commands):
        out = tmp_path / f"lb{i}"
        res = subprocess.run([sys.executable, "-m", "experiments.leaderboard", *cmd, "--quick", "--seeds", "1",
                              "--no-gif", "--no-progress", "--workers", "2", "--out", str(out)],
                             cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
        assert res.returncode == 0, res.stderr[-3000:]
        assert not [ln for ln in res.stderr.splitlines() if "Warning" in ln]
        text = (out / "leaderboard.md").read_text(encoding="utf-8")
        assert "SMOKE RUN" in text
        ranked = _table(text, "Ranking")
        names = [r["policy"] for r in ranked]
        ok, missing = lb.available_policies()
        expected = {"layered:pqa", "layered:ra", "lb_user", *(p for p in ok if p != "layered")}
        assert {n.removesuffix(" (privileged)") for n in names} == expected - set(missing)
        assert "orca (privileged)" in names or "orca" not in expected
        assert [int(r["rank"]) for r in ranked] == list(range(1, len(ranked) + 1))
        # the verdict: ranked by suite completion, which is the mean over the settings of per_seed.csv
        with (out / "per_seed.csv").open(newline="", encoding="utf-8") as fh:
            seeds = list(csv.DictReader(fh))
        suite = {}
        for r in ranked:
            mine = [float(s["completion"]) for s in seeds if s["method"] == r["policy"].removesuffix(" (privileged)")]
            assert len(mine) == len(lb.SUITE)  # one seed per setting
            suite[r["policy"]] = float(np.mean(mine))
            assert float(r["suite completion"].split()[0]) == pytest.approx(suite[r["policy"]], abs=5e-3)
        values = [suite[n] for n in names]
        assert values == sorted(values, reverse=True)
        per_setting = _table(text, "random, 10 % obstacles, 8 robots")
        assert {r["policy"] for r in per_setting} == set(names)
        assert {r["training agent-steps"] for r in per_setting if r["policy"] in ("apf", "lb_user")} == {"0"}
        page = browser_check(out / "leaderboard.html", tmp_path / f"lb{i}.png")
        assert page["broken"] == [] and not page["console"]
