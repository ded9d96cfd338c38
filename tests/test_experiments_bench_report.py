"""Tests of experiments.bench.report: it times the report of a finished run directory, and refuses a
directory that is none."""

from __future__ import annotations

import pytest

from experiments import runner
from experiments.bench import report as bench_report


def test_times_the_report_of_a_run_directory(tmp_path, capsys):
    from experiments.paper.args import make_specs, parse_args
    from experiments.paper.report import write_run_config
    from experiments.paper.run import run_paper

    args = parse_args(["--quick", "--densities", "0.1", "--strategies", "pqa,ra", "--start-points", "1",
                       "--periods", "2", "--arms", "none"])
    specs = make_specs(args)
    write_run_config(tmp_path, args, specs)
    runner.execute(specs, run_paper, tmp_path, progress=False)
    assert bench_report.main([str(tmp_path), "--repeat", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("paper: 2 runs loaded in ") and "(median " in out
    assert (tmp_path / "report.html").exists() and (tmp_path / "summary.md").exists()


def test_refuses_a_directory_that_is_no_run_directory(tmp_path):
    with pytest.raises(SystemExit):
        bench_report.main([str(tmp_path)])
