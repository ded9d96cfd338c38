"""Tests of experiments.files: atomic writes, CSV cells and JSON-ready values."""

from __future__ import annotations

import json

import numpy as np

from experiments import files


def test_atomic_csv_and_json_round_trip(tmp_path):
    rows = [{"a": 1, "b": 0.5}, {"a": 2, "c": "x", "b": float("nan")}]
    p = files.atomic_write_csv(tmp_path / "t.csv", rows)
    back = files.read_csv(p)
    assert [r["a"] for r in back] == ["1", "2"] and back[1]["b"] == "" and back[0]["c"] == ""
    j = files.atomic_write_json(tmp_path / "t.json",
                                 {"v": np.float32(1.5), "n": float("inf"), "k": np.int64(3)})
    assert json.loads(j.read_text()) == {"k": 3, "n": None, "v": 1.5}
    assert not [q for q in tmp_path.iterdir() if q.name.endswith(".tmp")]


def test_json_ready_makes_numpy_plain_and_non_finite_none():
    got = files.json_ready({"a": np.arange(3), 1: (np.float32(0.5), np.nan), "b": np.bool_(True), "c": [np.int64(4)]})
    assert got == {"a": [0, 1, 2], "1": [0.5, None], "b": True, "c": [4]}
    assert json.loads(json.dumps(got)) == got
