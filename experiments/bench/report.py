"""How long a study's report takes: ``build_report`` on the finished runs of a run directory.

    python -m experiments.bench.report runs/crowd-latest --repeat 3

Loads ``runs/*.json`` and ``config.json`` of the directory (a ``crowd`` or ``paper`` run directory) and
builds the whole report (tables, tests, figures, ``summary.md``, ``report.html``) ``--repeat`` times in
this process, printing the wall-clock and the CPU seconds of each (the CPU time is the steadier figure on a
shared machine) and their medians. The report is rewritten in place from the
same runs and arguments, so it comes out as it was (its reuse sentence then counts every run as reused).
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
import sys
import time
from pathlib import Path

from experiments import cli


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.bench.report", description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", help="a crowd or paper run directory with finished runs")
    p.add_argument("--repeat", type=cli.bounded_int(1, 100), default=3, help="reports to build (default 3)")
    args = p.parse_args(argv)
    out = Path(args.run_dir).expanduser().resolve()
    try:
        config = json.loads((out / "config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        p.error(f"{out} holds no readable config.json: {err}")
    experiment = config.get("experiment")
    if experiment not in ("crowd", "paper"):
        p.error(f"{out} is a {experiment!r} run directory; give a crowd or paper one")
    build_report = importlib.import_module(f"experiments.{experiment}.report").build_report
    t0 = time.perf_counter()
    records = [json.loads(f.read_text(encoding="utf-8")) for f in sorted((out / "runs").glob("*.json"))]
    load = time.perf_counter() - t0
    if not records:
        p.error(f"{out}/runs holds no finished run")
    study_args = argparse.Namespace(**config["args"])
    wall, cpu = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        build_report(out, records, study_args, {r["key"] for r in records})
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    print(f"{experiment}: {len(records)} runs loaded in {load:.1f} s; build_report wall "
          f"{', '.join(f'{s:.1f}' for s in wall)} s (median {statistics.median(wall):.1f} s), CPU "
          f"{', '.join(f'{s:.1f}' for s in cpu)} s (median {statistics.median(cpu):.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
