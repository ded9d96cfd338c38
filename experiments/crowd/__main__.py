"""``python -m experiments.crowd``: parse the flags, run every spec (resuming finished runs), report."""

from __future__ import annotations

import dataclasses
import sys

from experiments import cli
from experiments.crowd.args import identity, make_specs, parse_args
from experiments.crowd.report import build_report, terminal_table, write_run_config
from experiments.crowd.run import BATCHING, run_crowd
from experiments.crowd.spec import EXPERIMENT
from experiments.driver import drive


def main(argv: list[str] | None = None) -> int:
    cli.limit_threads()
    args = parse_args(argv)
    return drive(EXPERIMENT, args, make_specs(args), run_crowd, identity=identity(args), write_config=write_run_config,
                 build_report=build_report, terminal_table=terminal_table, out_arg="out_dir", backend=args.backend,
                 address=args.address,
                 batching=dataclasses.replace(BATCHING, size=args.batch_size) if args.batch_size else None)


if __name__ == "__main__":
    sys.exit(main())
