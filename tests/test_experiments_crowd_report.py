"""Tests of experiments.crowd.report: from the records of a tiny study, every table, figure and the
summary are written, without a warning."""

from __future__ import annotations

import csv
import warnings

from PIL import Image

from experiments import runner
from experiments.crowd.args import make_specs, parse_args
from experiments.crowd.report import build_report, terminal_table, write_run_config
from experiments.crowd.run import run_crowd


def test_report_of_a_tiny_study(tmp_path):
    args = parse_args(["--quick", "--agents", "2", "--densities", "0.1", "--seeds", "2", "--policy", "layered,apf"])
    specs = make_specs(args)
    write_run_config(tmp_path, args, specs)
    records = runner.execute(specs, run_crowd, tmp_path, progress=False, provenance={"git": "abc"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary = build_report(tmp_path, records, args, {records[0]["key"]})
    for name in ("robots", "teams", "per_seed", "results", "train_curves", "tests"):
        with open(tmp_path / f"{name}.csv") as fh:
            assert list(csv.DictReader(fh)), name
    for path in summary["figures"].values():
        with Image.open(path) as im:
            assert im.format in ("PNG", "GIF")
    text = (tmp_path / "summary.md").read_text()
    assert text.count("no verdict from 2 seed(s)") >= 6  # 2 seeds: differences, never verdicts
    assert " is better than " not in text and " is worse than " not in text
    assert "Smoke run" in text and f"1 of {len(records)} runs were reused" in text
    assert "layered:pqa" in terminal_table(summary)
