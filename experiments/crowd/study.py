"""The crowd study as the driver takes it (:class:`experiments.driver.Study`)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from experiments.crowd.args import identity, make_specs
from experiments.crowd.report import build_report, terminal_table, write_run_config
from experiments.crowd.run import BATCHING, run_crowd
from experiments.crowd.spec import EXPERIMENT
from experiments.driver import Study


def execute_options(args: argparse.Namespace) -> dict[str, Any]:
    """``--backend``, ``--address`` and ``--batch-size`` (0: every run alone) as :func:`experiments.runner.execute`
    takes them."""
    return {"backend": args.backend, "address": args.address,
            "batching": dataclasses.replace(BATCHING, size=args.batch_size) if args.batch_size else None}


STUDY = Study(EXPERIMENT, make_specs, identity, run_crowd, write_run_config, build_report, terminal_table,
              out_arg="out_dir", execute_options=execute_options)
