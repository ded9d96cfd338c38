"""The one driver of every study's ``__main__``: run directory, config, the runs (resuming finished ones),
the report, and what is printed at the end."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments import cli
from experiments.provenance import git_revision
from experiments.runner import ResultStore, execute, run_key

ReportFn = Callable[[Path, list[Mapping], argparse.Namespace, Collection[str]], Mapping[str, Any]]


def drive(experiment: str, args: argparse.Namespace, specs: Sequence[Any], run_fn: Callable[[Any], dict], *,
          write_config: Callable[[Path, argparse.Namespace, Sequence[Any]], Path], build_report: ReportFn,
          terminal_table: Callable[[Mapping[str, Any]], str], **execute_options: Any) -> int:
    """Run ``specs`` with ``run_fn`` into the run directory and report; returns the exit status."""
    out = cli.out_dir(args.out, experiment)
    write_config(out, args, specs)
    store = ResultStore(out)
    reused = {run_key(s) for s in specs if store.load(s) is not None}
    t0 = time.perf_counter()
    records = execute(specs, run_fn, out, workers=args.workers, desc=f"{experiment} runs",
                      progress=not args.no_progress, provenance={"git": git_revision()["commit"]}, **execute_options)
    summary = build_report(out, records, args, reused)
    print(terminal_table(summary))
    print(f"finished {len(records)} runs ({len(reused)} reused) in {time.perf_counter() - t0:.0f} s; "
          f"report: {out / 'summary.md'}")
    return 0
