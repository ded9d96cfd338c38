"""Tests of experiments.driver: a study is a Study record; the driver runs its specs in the run directory,
resumes finished runs, writes the config before running and reports after, and refuses an unusable --out."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from experiments import driver
from experiments.crowd.study import STUDY as CROWD
from experiments.paper.study import STUDY as PAPER


@dataclasses.dataclass(frozen=True)
class Spec:
    x: int

    def label(self) -> str:
        return f"x{self.x}"


def _toy(calls: list) -> driver.Study:
    def run(spec: Spec, out_dir: str) -> dict:
        calls.append((spec.x, Path(out_dir).name))
        return {"square": spec.x * spec.x}

    def write_config(out: Path, args, specs) -> Path:
        (out / "config.json").write_text(json.dumps({"n": args.n}))
        return out / "config.json"

    def build_report(out: Path, records, args, reused) -> dict:
        return {"squares": sorted(r["result"]["square"] for r in records), "reused": len(reused)}

    return driver.Study("toy", lambda a: [Spec(i) for i in range(a.n)], lambda a: {"n": a.n}, run, write_config,
                        build_report, lambda s: f"squares {s['squares']} reused {s['reused']}", out_arg="out_dir")


def _args(out, n=3):
    return argparse.Namespace(out=str(out), n=n, workers=1, no_progress=True)


def test_the_driver_runs_a_study_record_and_resumes_it(tmp_path, capsys):
    calls: list = []
    study = _toy(calls)
    assert driver.drive(study, _args(tmp_path / "run")) == 0
    assert sorted(calls) == [(0, "run"), (1, "run"), (2, "run")]
    out = capsys.readouterr().out
    assert "squares [0, 1, 4] reused 0" in out and "report:" in out
    assert json.loads((tmp_path / "run" / "config.json").read_text()) == {"n": 3}
    calls.clear()
    assert driver.drive(study, _args(tmp_path / "run")) == 0  # every run finished: nothing flies again
    assert calls == [] and "squares [0, 1, 4] reused 3" in capsys.readouterr().out


def test_an_unusable_out_is_exit_status_2_with_the_reason(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert driver.drive(_toy([]), _args(tmp_path / "file" / "below")) == 2
    assert "error:" in capsys.readouterr().err


def test_the_studies_are_study_records():
    assert (CROWD.name, PAPER.name) == ("crowd", "paper")
    assert CROWD.out_arg == "out_dir" and PAPER.out_arg is None
    opts = CROWD.execute_options(argparse.Namespace(backend="process", address=None, batch_size=0))
    assert opts == {"backend": "process", "address": None, "batching": None}  # 0: every run alone
    batched = CROWD.execute_options(argparse.Namespace(backend="process", address=None, batch_size=8))
    assert batched["batching"].size == 8
