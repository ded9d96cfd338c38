"""``python -m experiments.crowd``: parse the flags, run every spec (resuming finished runs), report."""

from __future__ import annotations

import sys

from experiments import cli
from experiments.crowd.args import parse_args
from experiments.crowd.study import STUDY
from experiments.driver import drive


def main(argv: list[str] | None = None) -> int:
    cli.limit_threads()
    return drive(STUDY, parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
