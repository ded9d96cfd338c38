"""Tests of experiments.tables: grouping, means of finite values, cell and table formats."""

from __future__ import annotations

import math

from experiments import tables


def test_group_by_keeps_first_seen_order_and_nanmean_skips_missing():
    rows = [{"s": "ra", "v": 1}, {"s": "pqa", "v": 3}, {"s": "ra", "v": 5}]
    groups = tables.group_by(rows, ["s"])
    assert list(groups) == [("ra",), ("pqa",)] and [r["v"] for r in groups[("ra",)]] == [1, 5]
    assert tables.nanmean([1.0, float("nan"), None, 3.0]) == 2.0 and math.isnan(tables.nanmean([]))


def test_markdown_table_and_formats():
    t = tables.markdown_table(["a", "b"], [[1, tables.fmt_ci(1.0, 0.5, 1.5)]])
    assert t.splitlines() == ["| a | b |", "|---|---|", "| 1 | 1 [0.5, 1.5] |"]
    assert tables.fmt_ci(float("nan"), 0, 0) == "n/a" and tables.fmt_ci(2.0, float("nan"), 3) == "2 [n/a]"
    assert tables.fmt_metric({"x": 1.0, "x_lo": 0.5, "x_hi": 2.0}, "x") == "1 [0.5, 2]"
    assert tables.fmt_diff({}) == "n/a" and tables.fmt_p(0.0312) == "0.031"
    assert tables.fmt_p(float("nan")) == "undefined"
