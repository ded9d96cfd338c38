"""Tests of experiments.runner: keys, seeds, atomic files, skip-finished and the process pool."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from experiments import runner


@dataclass(frozen=True)
class ToySpec:
    """A run spec for the tests: draws ``n`` numbers from a generator seeded by its key."""

    name: str
    seed: int
    n: int = 3

    def label(self) -> str:
        return f"{self.name}/s{self.seed}"


def toy_run(spec: ToySpec) -> dict:
    """Module-level run function (picklable): a pure function of the spec."""
    rng = np.random.default_rng(runner.seed_sequence(spec.name, spec.seed))
    draws = rng.random(spec.n)
    rows = [{"i": i, "x": float(x)} for i, x in enumerate(draws)]
    return {"tables": {"draws": rows}, "total": float(draws.sum())}


def test_run_key_is_deterministic_and_safe():
    a, b = ToySpec("a", 1), ToySpec("a", 1)
    assert runner.run_key(a) == runner.run_key(b)
    assert runner.run_key(a) != runner.run_key(ToySpec("a", 2))
    assert "/" not in runner.run_key(a) and runner.run_key(a).startswith("a-s1-")


def test_spec_must_be_a_dataclass():
    with pytest.raises(ValueError, match="dataclass"):
        runner.run_key({"a": 1})


def test_seed_sequence_depends_only_on_material():
    s1 = runner.derive_seeds("x", 3, n=4)
    assert s1 == runner.derive_seeds("x", 3, n=4)
    assert s1 != runner.derive_seeds("x", 4, n=4)
    assert len(set(s1)) == 4


def test_atomic_csv_and_json_round_trip(tmp_path):
    rows = [{"a": 1, "b": 0.5}, {"a": 2, "c": "x", "b": float("nan")}]
    p = runner.atomic_write_csv(tmp_path / "t.csv", rows)
    back = runner.read_csv(p)
    assert [r["a"] for r in back] == ["1", "2"] and back[1]["b"] == "" and back[0]["c"] == ""
    j = runner.atomic_write_json(tmp_path / "t.json",
                                 {"v": np.float32(1.5), "n": float("inf"), "k": np.int64(3)})
    assert json.loads(j.read_text()) == {"k": 3, "n": None, "v": 1.5}
    assert not [q for q in tmp_path.iterdir() if q.name.endswith(".tmp")]


def test_execute_skips_finished_and_ignores_corrupt(tmp_path):
    specs = [ToySpec("a", s) for s in range(3)]
    recs = runner.execute(specs, toy_run, tmp_path, progress=False)
    assert [r["spec"]["seed"] for r in recs] == [0, 1, 2]
    store = runner.ResultStore(tmp_path)
    first = store.path(runner.run_key(specs[0]))
    mtime = first.stat().st_mtime_ns
    # a half-written file (as left by a kill without atomic writes) must not be trusted
    broken = store.path(runner.run_key(specs[1]))
    broken.write_text(broken.read_text()[:20])
    recs2 = runner.execute(specs, toy_run, tmp_path, progress=False)
    assert first.stat().st_mtime_ns == mtime  # skipped
    assert json.loads(broken.read_text())["result"] == recs[1]["result"]  # rerun, same result
    assert [r["result"] for r in recs2] == [r["result"] for r in recs]


def test_process_pool_matches_serial(tmp_path):
    specs = [ToySpec("b", s, n=5) for s in range(3)]
    serial = runner.execute(specs, toy_run, tmp_path / "serial", workers=1, progress=False)
    pooled = runner.execute(specs, toy_run, tmp_path / "pool", workers=2, progress=False)
    assert [r["result"] for r in serial] == [r["result"] for r in pooled]


def test_collect_tables_prefixes_spec_columns(tmp_path):
    recs = runner.execute([ToySpec("c", 0, n=2), ToySpec("c", 1, n=2)], toy_run, tmp_path, progress=False)
    tables = runner.collect_tables(recs, ["name", "seed"])
    assert [(r["seed"], r["i"]) for r in tables["draws"]] == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_execute_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="backend"):
        runner.execute([ToySpec("a", 0)], toy_run, tmp_path, backend="slurm")
    with pytest.raises(ValueError, match="workers"):
        runner.execute([ToySpec("a", 0)], toy_run, tmp_path, workers=0)
    with pytest.raises(ValueError, match="same key"):
        runner.execute([ToySpec("a", 0), ToySpec("a", 0)], toy_run, tmp_path)


def test_records_carry_provenance(tmp_path):
    recs = runner.execute([ToySpec("p", 0)], toy_run, tmp_path, progress=False, provenance={"git": "abc"})
    assert recs[0]["provenance"] == {"git": "abc"}
    assert json.loads(runner.ResultStore(tmp_path).path(recs[0]["key"]).read_text())["provenance"] == {"git": "abc"}
