"""Reproduce section IV of the paper: PQA vs RA for one robot among static obstacles (Fig. 5-7).

    python -m experiments.paper                      # the published protocol, default seeds
    python -m experiments.paper --quick              # a smoke budget (seconds)

Modules, in the order the data flows through them (each imports only modules before it):
:mod:`~experiments.paper.spec` (what a run is: protocol, curriculum, seeds), :mod:`~experiments.paper.args`,
:mod:`~experiments.paper.run`, :mod:`~experiments.paper.metrics` (the metrics vocabulary),
:mod:`~experiments.paper.tables`, :mod:`~experiments.paper.figures`, :mod:`~experiments.paper.summary`,
:mod:`~experiments.paper.report` and ``__main__``. Strategies: ``pqa``, ``ra`` (uniform random selection,
the paper's baseline) and ``boltzmann`` (eq. 4 without the prior: separates the prior from the selection
rule) by default; any name of the layered learner's strategy vocabulary may be given.
"""
