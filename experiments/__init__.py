"""Experiments of swarmpqa: the crowd study (``python -m experiments.crowd --agents 8``) and the paper's
Fig. 5-7 (``python -m experiments.paper``), one package each, built on shared layers: ``runner`` (runs,
result files, backends), ``cli`` (flags and the strategy vocabulary), ``episodes`` (one episode of any
policy), ``stats`` (intervals and tests), ``tables`` (tidy helpers and formats), ``provenance`` and
``plots``."""
