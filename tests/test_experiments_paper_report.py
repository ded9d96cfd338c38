"""Tests of experiments.paper.report: from the records of tiny runs, every table, figure, the summary and
``report.html`` are written without a warning; the page opens in headless Chromium with every figure."""

from __future__ import annotations

import re
import warnings

from PIL import Image

from experiments import runner
from experiments.paper.args import make_specs, parse_args
from experiments.paper.report import build_report
from experiments.paper.run import run_paper


def test_report_of_tiny_runs(tmp_path, browser_check):
    args = parse_args(["--quick", "--densities", "0.1", "--strategies", "pqa,ra", "--start-points", "1",
                       "--periods", "3", "--arms", "online"])
    records = runner.execute(make_specs(args), run_paper, tmp_path, progress=False, provenance={"git": "abc"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary = build_report(tmp_path, records, args)
    for path in summary["figures"].values():
        with Image.open(path) as im:
            assert im.format == "PNG"
    text = (tmp_path / "summary.md").read_text()
    assert "## Verdict" in text and "All 3 runs ran in this invocation (revision abc)" in text
    arms = {r["strategy"] for r in summary["results"]}
    assert arms == {"pqa", "ra", "pqa+online"}
    compared = {t["comparison"] for t in summary["tests"]}
    assert {"pqa vs ra", "pqa+online vs pqa"} <= compared and "## Arms" in text
    assert text.splitlines()[2].startswith("> **Smoke run") and "**no verdict (smoke run)**" in text
    assert "**reproduced**" not in text and "**contradicted" not in text
    assert "Holm's correction" in text and "steps over the periods both strategies completed" in text
    assert "(conditional: completed periods)" in text and not re.search(r"\bnan\b", text, re.IGNORECASE)
    lines = text.splitlines()
    for i in [i for i, ln in enumerate(lines) if ln.startswith("|---")]:  # every table: its caption just above
        assert lines[i - 3].startswith("*") and "mean" in lines[i - 3], lines[i - 1]
    seen = browser_check(tmp_path / "report.html", tmp_path / "report_screenshot.png")
    assert seen == {"images": len(summary["figures"]), "broken": [], "console": []}
