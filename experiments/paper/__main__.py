"""``python -m experiments.paper``: parse the flags, run every spec (resuming finished runs), report."""

from __future__ import annotations

import sys

from experiments import cli
from experiments.driver import drive
from experiments.paper.args import identity, make_specs, parse_args
from experiments.paper.report import build_report, write_run_config
from experiments.paper.run import run_paper
from experiments.paper.spec import EXPERIMENT
from experiments.paper.summary import terminal_table


def main(argv: list[str] | None = None) -> int:
    cli.limit_threads()
    args = parse_args(argv)
    return drive(EXPERIMENT, args, make_specs(args), run_paper, identity=identity(args),
                 write_config=write_run_config,
                 build_report=build_report, terminal_table=terminal_table)


if __name__ == "__main__":
    sys.exit(main())
