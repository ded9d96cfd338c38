"""The paper reproduction as the driver takes it (:class:`experiments.driver.Study`)."""

from __future__ import annotations

from experiments.driver import Study
from experiments.paper.args import identity, make_specs
from experiments.paper.report import build_report, write_run_config
from experiments.paper.run import run_paper
from experiments.paper.spec import EXPERIMENT
from experiments.paper.summary import terminal_table

STUDY = Study(EXPERIMENT, make_specs, identity, run_paper, write_run_config, build_report, terminal_table)
