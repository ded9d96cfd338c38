"""The one driver of every study's ``__main__``: the run directory (:mod:`experiments.rundir`), config, the
runs (resuming finished ones), the report, and what is printed at the start and the end."""

from __future__ import annotations

import argparse
import functools
import sys
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments.provenance import git_revision
from experiments.rundir import RunDirError, run_directory
from experiments.runner import ResultStore, execute, run_key

ReportFn = Callable[[Path, list[Mapping], argparse.Namespace, Collection[str]], Mapping[str, Any]]


def drive(experiment: str, args: argparse.Namespace, specs: Sequence[Any], run_fn: Callable[[Any], dict], *,
          identity: Mapping[str, Any], write_config: Callable[[Path, argparse.Namespace, Sequence[Any]], Path],
          build_report: ReportFn, terminal_table: Callable[[Mapping[str, Any]], str],
          out_arg: str | None = None, **execute_options: Any) -> int:
    """Run ``specs`` with ``run_fn`` in this invocation's run directory and report; returns the exit status
    (2, with the reason on stderr, when the run directory cannot be used). With ``out_arg``, ``run_fn`` is
    called as ``run_fn(spec, **{out_arg: run_directory})``, for files a run keeps beside its record (the
    record stays a function of the spec)."""
    try:
        with run_directory(args.out, experiment, identity) as (out, resumed):
            print(f"run directory: {out}{' (resuming an earlier run)' if resumed else ''}", flush=True)
            if out_arg:
                run_fn = functools.partial(run_fn, **{out_arg: str(out)})
            return _run(experiment, args, specs, run_fn, out, write_config, build_report, terminal_table,
                        execute_options)
    except RunDirError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


def _run(experiment, args, specs, run_fn, out, write_config, build_report, terminal_table, execute_options) -> int:
    write_config(out, args, specs)
    store = ResultStore(out)
    reused = {run_key(s) for s in specs if store.load(s) is not None}
    t0 = time.perf_counter()
    records = execute(specs, run_fn, out, workers=args.workers, desc=f"{experiment} runs",
                      progress=not args.no_progress, provenance={"git": git_revision()["commit"]}, **execute_options)
    summary = build_report(out, records, args, reused)
    print(terminal_table(summary))
    print(f"finished {len(records)} runs ({len(reused)} reused) in {time.perf_counter() - t0:.0f} s; "
          f"report: {out / 'report.html'} (text: {out / 'summary.md'})")
    print(f"run directory: {out}")
    return 0
