"""Experiments of swarmpqa: the paper's Fig. 5-7 (``python -m experiments.paper``) and the crowd study
(``python -m experiments.crowd --agents 8``), built on a shared runner, report and plotting layer."""
