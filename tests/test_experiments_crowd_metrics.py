"""Tests of experiments.crowd.metrics: every metric has a label and direction; names of settings."""

from __future__ import annotations

from experiments.crowd import metrics


def test_vocabulary_is_complete():
    assert set(metrics.TESTED) <= set(metrics.METRICS) and set(metrics.HEADLINE) <= set(metrics.LABELS)
    assert all(better in ("higher", "lower", None) for _, better in metrics.LABELS.values())
    assert set(metrics.CONDITIONAL) <= set(metrics.METRICS)
    assert all("conditional" in metrics.METRICS[m][0] for m in metrics.CONDITIONAL)  # flagged in every label


def test_privileged_baselines_are_marked():
    assert metrics.shown("orca") == "orca (privileged)" and metrics.is_privileged("orca")
    assert metrics.shown("apf") == "apf" and metrics.shown("layered:pqa") == "layered:pqa"


def test_names():
    assert metrics.method_of({"policy": "layered", "strategy": "ra"}) == "layered:ra"
    assert metrics.method_of({"policy": "apf", "strategy": "-"}) == "apf"
    assert metrics.panel_name(("random", 0.1, 1)) == "random, 10 % obstacles, 1 robot"
    assert metrics.setting_of({"scenario": "doorway", "density": 0.2, "n_agents": 8, "x": 1}) == ("doorway", 0.2, 8)
