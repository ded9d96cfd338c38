"""Tests of experiments.crowd.report: from the records of a tiny study, every table, figure, the summary and
``report.html`` are written without a warning; the page opens in headless Chromium with every figure."""

from __future__ import annotations

import csv
import re
import warnings

import pytest
from PIL import Image

from experiments import runner
from experiments.crowd.args import make_specs, parse_args
from experiments.crowd.report import build_report, terminal_table, write_run_config
from experiments.crowd.run import run_crowd

# a real (not --quick) study of 2 seeds, on a tiny budget: two robot counts for the congestion figures,
# and the privileged ORCA beside the observation-only APF
TINY = ["--agents", "1,2", "--densities", "0.1", "--scenario", "random", "--seeds", "2", "--train-periods", "2",
        "--eval-every", "1", "--eval-episodes", "1", "--max-steps", "50", "--policy", "layered,apf,orca"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    pytest.importorskip("pyrvo")
    out = tmp_path_factory.mktemp("crowd")
    args = parse_args(TINY)
    specs = make_specs(args)
    write_run_config(out, args, specs)
    records = runner.execute(specs, run_crowd, out, progress=False, provenance={"git": "abc"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary = build_report(out, records, args, {records[0]["key"]})
    return out, records, summary


def test_report_of_a_tiny_study(tiny):
    out, records, summary = tiny
    for name in ("robots", "teams", "per_seed", "results", "train_curves", "tests"):
        with open(out / f"{name}.csv") as fh:
            assert list(csv.DictReader(fh)), name
    assert {"final_completion", "final_steps_charged", "congestion_completion", "trajectory", "gif",
            "learning"} <= set(summary["figures"])
    for path in summary["figures"].values():
        with Image.open(path) as im:
            assert im.format in ("PNG", "GIF")
    text = (out / "summary.md").read_text()
    assert "**2 seeds per setting**: fewer than 5" in text.splitlines()[2]  # labelled at the top
    assert text.count("no verdict from 2 seeds") >= 6  # 2 seeds: differences, never verdicts
    assert " is better than " not in text and " is worse than " not in text
    assert f"1 of {len(records)} runs were reused" in text
    assert "Holm's correction" in text and "Wilcoxon p = " in text
    assert "orca (privileged)" in text and "apf (privileged)" not in text
    assert "steps to goal (conditional: arrived robots only)" in text and "steps to goal on the robot-tasks" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE) and "from 0 to 0" not in text
    lines = text.splitlines()
    for i in [i for i, ln in enumerate(lines) if ln.startswith("|---")]:  # every table: its caption just above
        assert lines[i - 3].startswith("*") and "mean" in lines[i - 3], lines[i - 1]
    assert "orca (privileged)" in terminal_table(summary)


def test_report_html_opens_in_a_browser_with_every_figure(tiny, browser_check):
    out, _, summary = tiny
    page = out / "report.html"
    text = page.read_text()
    assert text.count("<img ") == len(summary["figures"]) and "<h2>PQA against RA</h2>" in text
    seen = browser_check(page, out / "report_screenshot.png")
    assert seen == {"images": len(summary["figures"]), "broken": [], "console": []}
