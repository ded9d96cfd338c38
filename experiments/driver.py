"""The one driver of every study's ``__main__``: the run directory (:mod:`experiments.rundir`), config, the
runs (resuming finished ones), the report, and what is printed at the start and the end. A study is a
:class:`Study` record of its own parts; ``python -m experiments.crowd`` is ``drive(crowd.study.STUDY, args)``."""

from __future__ import annotations

import argparse
import functools
import sys
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.collector import few_collections
from experiments.provenance import git_revision
from experiments.rundir import RunDirError, run_directory
from experiments.runner import ResultStore, execute

ReportFn = Callable[[Path, list[Mapping], argparse.Namespace, Collection[str]], Mapping[str, Any]]


def _no_options(args: argparse.Namespace) -> Mapping[str, Any]:
    return {}


@dataclass(frozen=True)
class Study:
    """What a study hands the driver; everything else (its flags, specs, runs, tables, figures, summary)
    stays in the study's own package (``experiments.crowd``, ``experiments.paper``).

    ``name`` prefixes the run directory; ``make_specs`` and ``identity`` turn the parsed flags into the runs
    and into what a resumed run directory must match; ``run`` flies one spec (called with ``out_arg=`` the
    run directory where a run keeps files beside its record); ``write_config`` writes the full config,
    ``build_report`` the report of the finished records (and returns its summary), ``terminal_table`` the
    summary's lines for the terminal; ``execute_options`` the flags' options of
    :func:`experiments.runner.execute` (backend, batching).
    """

    name: str
    make_specs: Callable[[argparse.Namespace], Sequence[Any]]
    identity: Callable[[argparse.Namespace], Mapping[str, Any]]
    run: Callable[..., dict]
    write_config: Callable[[Path, argparse.Namespace, Sequence[Any]], Path]
    build_report: ReportFn
    terminal_table: Callable[[Mapping[str, Any]], str]
    out_arg: str | None = None
    execute_options: Callable[[argparse.Namespace], Mapping[str, Any]] = _no_options


def drive(study: Study, args: argparse.Namespace) -> int:
    """Run ``study``'s specs for the parsed flags ``args`` in this invocation's run directory and report;
    returns the exit status (2, with the reason on stderr, when the run directory cannot be used)."""
    specs = study.make_specs(args)
    try:
        with run_directory(args.out, study.name, study.identity(args)) as (out, resumed):
            print(f"run directory: {out}{' (resuming an earlier run)' if resumed else ''}", flush=True)
            run_fn = functools.partial(study.run, **{study.out_arg: str(out)}) if study.out_arg else study.run
            return _run(study, args, specs, run_fn, out)
    except RunDirError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


def _run(study: Study, args: argparse.Namespace, specs: Sequence[Any], run_fn: Callable[[Any], dict],
         out: Path) -> int:
    study.write_config(out, args, specs)
    finished = ResultStore(out).finished(specs)
    reused = set(finished)
    t0 = time.perf_counter()
    with few_collections():  # the runs flown in this process and the report
        records = execute(specs, run_fn, out, workers=args.workers, desc=f"{study.name} runs",
                          progress=not args.no_progress, provenance={"git": git_revision()["commit"]},
                          finished=finished, **study.execute_options(args))
        summary = study.build_report(out, records, args, reused)
    print(study.terminal_table(summary))
    print(f"finished {len(records)} runs ({len(reused)} reused) in {time.perf_counter() - t0:.0f} s; "
          f"report: {out / 'report.html'} (text: {out / 'summary.md'})")
    print(f"run directory: {out}")
    return 0
