"""Tests of experiments.tables: grouping, means of finite values, cell and table formats."""

from __future__ import annotations

import math

from experiments import stats, tables


def test_group_by_keeps_first_seen_order_and_nanmean_skips_missing():
    rows = [{"s": "ra", "v": 1}, {"s": "pqa", "v": 3}, {"s": "ra", "v": 5}]
    groups = tables.group_by(rows, ["s"])
    assert list(groups) == [("ra",), ("pqa",)] and [r["v"] for r in groups[("ra",)]] == [1, 5]
    assert tables.nanmean([1.0, float("nan"), None, 3.0]) == 2.0 and math.isnan(tables.nanmean([]))


def test_mean_rows_gives_each_group_its_mean_and_clipped_interval():
    rows = [{"s": "ra", "v": 0.9, "w": 1.0}, {"s": "pqa", "v": 0.2, "w": float("nan")},
            {"s": "ra", "v": 1.0, "w": 3.0}, {"s": "pqa", "v": 0.4, "w": 5.0}]
    out = tables.mean_rows(rows, ["s"], ["v", "w"], bounds=lambda m: (0.0, 1.0) if m == "v" else (-math.inf, math.inf))
    assert [(r["s"], r["seeds"]) for r in out] == [("ra", 2), ("pqa", 2)]
    ra, pqa = out
    assert math.isclose(ra["v"], 0.95) and ra["v_hi"] == 1.0 and ra["v_lo"] < 0.95  # clipped to the metric's range
    assert (ra["v"], ra["v_lo"], ra["v_hi"], ra["v_n"]) == stats.mean_ci([0.9, 1.0], bounds=(0.0, 1.0))
    assert pqa["w"] == 5.0 and pqa["w_n"] == 1 and math.isnan(pqa["w_lo"])  # one finite value: no interval
    assert ra["w_hi"] > 3.0  # unbounded metric: the t-interval as is


def test_markdown_table_and_formats():
    t = tables.markdown_table(["a", "b"], [[1, tables.fmt_ci(1.0, 0.5, 1.5)]])
    assert t.splitlines() == ["| a | b |", "|---|---|", "| 1 | 1 [0.5, 1.5] |"]
    assert tables.fmt_ci(float("nan"), 0, 0) == "n/a" and tables.fmt_ci(2.0, float("nan"), 3) == "2 [n/a]"
    assert tables.fmt_metric({"x": 1.0, "x_lo": 0.5, "x_hi": 2.0}, "x") == "1 [0.5, 2]"
    assert tables.fmt_diff({}) == "n/a"
    row = {"x": 2.0, "x_lo": 1.0, "x_hi": 3.0, "x_n": 3, "seeds": 5}
    assert tables.fmt_metric(row, "x") == "2 [1, 3] (3 of 5 seeds)"  # the cell says which seeds it stands on
    assert tables.fmt_metric({**row, "x_n": 5}, "x") == "2 [1, 3]"
    assert tables.plural(1, "seed") == "1 seed" and tables.plural(5, "seed") == "5 seeds"


def test_banner_labels_smoke_runs_and_runs_of_too_few_seeds():
    assert tables.banner(True, 1, 5)[0].startswith("> **Smoke run")
    assert "fewer than 5" in tables.banner(False, 2, 5)[0] and tables.banner(False, 5, 5) == []
