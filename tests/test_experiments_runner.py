"""Tests of experiments.runner: keys, seeds, the result store, skip-finished and the process pool."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from experiments import files, runner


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


def unordered_run(spec: ToySpec) -> dict:
    """Rows whose keys are not in sorted order (what a fresh run holds in memory)."""
    return {"tables": {"rows": [{"z": spec.seed, "a": 1.0, "m": "x"}]}}


def test_fresh_and_resumed_runs_give_the_same_columns_in_the_same_order(tmp_path):
    specs = [ToySpec("o", s) for s in range(3)]
    runner.execute(specs[:1], unordered_run, tmp_path, progress=False)  # a sweep killed after one run...
    resumed = runner.collect_tables(runner.execute(specs, unordered_run, tmp_path, progress=False), ["name", "seed"])
    fresh = runner.collect_tables(runner.execute(specs, unordered_run, tmp_path / "fresh", progress=False),
                                  ["name", "seed"])
    expected = [["name", "seed", "a", "m", "z"]] * 3
    assert [list(r) for r in resumed["rows"]] == [list(r) for r in fresh["rows"]] == expected
    files.atomic_write_csv(tmp_path / "a.csv", resumed["rows"])
    files.atomic_write_csv(tmp_path / "b.csv", fresh["rows"])
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


def test_an_edited_run_file_is_redone(tmp_path):
    specs = [ToySpec("e", 0)]
    rec = runner.execute(specs, toy_run, tmp_path, progress=False)[0]
    path = runner.ResultStore(tmp_path).path(rec["key"])
    data = json.loads(path.read_text())
    assert data["sha256"] == rec["sha256"] and len(rec["sha256"]) == 64
    data["result"]["total"] = 123.0  # the spec still matches: only the checksum tells
    path.write_text(json.dumps(data))
    assert runner.ResultStore(tmp_path).load(specs[0]) is None
    again = runner.execute(specs, toy_run, tmp_path, progress=False)[0]
    assert again["result"] == rec["result"] and json.loads(path.read_text())["result"]["total"] != 123.0


def failing_run(spec: ToySpec) -> dict:
    if spec.seed == 1:
        raise ValueError(f"boom in run {spec.seed}")
    return toy_run(spec)


def test_the_pool_reports_the_workers_real_error(tmp_path, monkeypatch):
    specs = [ToySpec("f", s) for s in range(3)]
    with pytest.raises(ValueError, match="boom in run 1"):
        runner.execute(specs, failing_run, tmp_path, workers=2, progress=False)
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    class DiesWhileSubmitting(ProcessPoolExecutor):
        calls = 0

        def submit(self, *args, **kwargs):
            DiesWhileSubmitting.calls += 1
            if DiesWhileSubmitting.calls == 2:
                raise BrokenProcessPool("a worker died while jobs were being submitted")
            return super().submit(*args, **kwargs)

    monkeypatch.setattr(runner, "ProcessPoolExecutor", DiesWhileSubmitting)
    with pytest.raises(BrokenProcessPool, match="worker died"):  # not UnboundLocalError from the error path
        runner.execute(specs, toy_run, tmp_path / "broken", workers=2, progress=False)


_DRIVER = """
import sys, time
from dataclasses import dataclass
sys.path.insert(0, {root!r})
from experiments import runner

@dataclass(frozen=True)
class Spec:
    i: int

def slow(spec):
    time.sleep(120)
    return {{}}

runner.execute([Spec(0), Spec(1)], slow, {out!r}, backend="ray", workers=2, progress=False)
"""


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_a_killed_ray_driver_leaves_no_ray_process(tmp_path, sig):
    pytest.importorskip("ray")
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from experiments.ray_watchdog import _alive, _descendants, _stat

    root = str(Path(__file__).resolve().parents[1])
    driver = subprocess.Popen([sys.executable, "-c", _DRIVER.format(root=root, out=str(tmp_path))],
                              env=dict(os.environ, OMP_NUM_THREADS="1"), start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seen: dict[int, str] = {}
    deadline = time.time() + 120
    try:
        while time.time() < deadline:  # until the cluster runs both tasks
            for pid in _descendants({driver.pid}):
                st = _stat(pid)
                if st is not None:
                    seen.setdefault(pid, st[2])
            names = []
            for pid in seen:
                try:
                    names.append(open(f"/proc/{pid}/cmdline", "rb").read())
                except OSError:
                    pass
            if sum(b"ray::slow" in n or b"ray::_timed_call" in n for n in names) >= 2:
                break
            time.sleep(0.5)
        else:
            pytest.fail("the Ray cluster did not start its tasks")
        time.sleep(1.0)
        for pid in _descendants({driver.pid}):  # the agents too
            st = _stat(pid)
            if st is not None:
                seen.setdefault(pid, st[2])
        os.kill(driver.pid, getattr(signal, sig))  # SIGTERM: ray.shutdown(); SIGKILL: the watchdog
        driver.wait()
        deadline = time.time() + 10  # the watchdog looks every 0.5 s (Ray alone takes a minute or more)
        while time.time() < deadline and any(_alive(p, s) for p, s in seen.items()):
            time.sleep(0.5)
        left = [p for p, s in seen.items() if _alive(p, s)]
        assert not left, [open(f"/proc/{p}/cmdline", "rb").read()[:80] for p in left]
        assert len(seen) >= 4  # GCS, raylet, agents, workers: the test saw the cluster it killed
    finally:
        for p, s in seen.items():
            if _alive(p, s):
                os.kill(p, signal.SIGKILL)


def toy_batch(specs: list) -> list:
    """A batch function: the results ``toy_run`` gives each spec alone (module level: picklable)."""
    return [toy_run(s) for s in specs]


def toy_key(spec: ToySpec):
    return None if spec.name == "alone" else spec.n


TOY_BATCHING = runner.Batching(toy_key, toy_batch, size=3)


def test_units_group_by_key_bound_their_size_and_feed_every_worker():
    specs = [ToySpec("a", s, n=2) for s in range(7)] + [ToySpec("b", 0, n=3), ToySpec("alone", 0)]
    units = runner.units_of(specs, TOY_BATCHING, workers=1)
    sizes = sorted(len(u) for u, batched in units if batched)
    assert sizes == [1, 2, 2, 3] and [u for u, batched in units if not batched] == [[ToySpec("alone", 0)]]
    assert sorted(s.seed for u, batched in units if batched for s in u if s.name == "a") == list(range(7))
    few = runner.units_of([ToySpec("a", s) for s in range(4)], runner.Batching(toy_key, toy_batch, size=64),
                          workers=2)
    assert len(few) == 2 and sorted(len(u) for u, _ in few) == [2, 2]
    assert runner.units_of(specs, None) == [([s], False) for s in specs]


@pytest.mark.parametrize("workers", [1, 2])
def test_batched_units_give_the_records_of_runs_alone(tmp_path, workers):
    specs = [ToySpec("a", s, n=2) for s in range(5)] + [ToySpec("alone", 1)]
    plain = runner.execute(specs, toy_run, tmp_path / "plain", progress=False)
    batched = runner.execute(specs, toy_run, tmp_path / "batched", workers=workers, progress=False,
                             batching=TOY_BATCHING)
    assert [r["result"] for r in batched] == [r["result"] for r in plain]
    again = runner.execute(specs, toy_run, tmp_path / "batched", progress=False, batching=TOY_BATCHING)
    assert [r["finished_at"] for r in again] == [r["finished_at"] for r in batched]  # resumed: nothing rerun


def short_batch(specs: list) -> list:
    return [toy_run(s) for s in specs[:-1]]


def test_a_batch_that_loses_a_result_is_an_error(tmp_path):
    with pytest.raises(TypeError, match="returned 1 results"):
        runner.execute([ToySpec("a", 0), ToySpec("a", 1)], toy_run, tmp_path, progress=False,
                       batching=runner.Batching(toy_key, short_batch))


def test_a_saved_record_carries_the_checksum_a_load_recomputes(tmp_path):
    store = runner.ResultStore(tmp_path, {"rev": "x"})
    result = {"rows": [{"a": 1, "b": 0.1 + 0.2, "c": None, "d": True, "e": "s", "f": np.float32(0.5),
                        "g": np.arange(3), "h": float("nan"), "i": (1, 2.5)}], "n": np.int64(7)}
    record = store.save(ToySpec("z", 3), result, 1.0)
    assert record["sha256"] == runner._content_sha256(record)
    assert store.load(ToySpec("z", 3)) == record
    assert record["result"]["rows"][0] == {"a": 1, "b": 0.1 + 0.2, "c": None, "d": True, "e": "s", "f": 0.5,
                                           "g": [0, 1, 2], "h": None, "i": [1, 2.5]}


def test_the_checksum_is_checked_over_the_saved_text_and_any_other_layout_is_dumped_again(tmp_path):
    specs = [ToySpec("t", 0)]
    rec = runner.execute(specs, toy_run, tmp_path, progress=False)[0]
    path = runner.ResultStore(tmp_path).path(rec["key"])
    text = path.read_text()
    assert text.endswith(f', "sha256": "{rec["sha256"]}"}}\n')  # the layout the text check reads
    total = json.dumps(rec["result"]["total"])
    path.write_text(text.replace(f'"total": {total}', '"total": 123.0'))  # edited in place, layout kept
    assert '"total": 123.0' in path.read_text() and runner.ResultStore(tmp_path).load(specs[0]) is None
    path.write_text(json.dumps(rec, indent=2))  # another layout, content and checksum intact: still finished
    assert runner.ResultStore(tmp_path).load(specs[0]) == rec
    data = dict(rec, elapsed_s=rec["elapsed_s"] + 1)  # ... but not once its content changed
    path.write_text(json.dumps(data, indent=2))
    assert runner.ResultStore(tmp_path).load(specs[0]) is None


def test_records_the_caller_read_are_not_read_again(tmp_path, monkeypatch):
    specs = [ToySpec("k", s) for s in range(3)]
    runner.execute(specs[:2], toy_run, tmp_path, progress=False)
    finished = runner.ResultStore(tmp_path).finished(specs)
    assert sorted(finished) == sorted(runner.run_key(s) for s in specs[:2])
    monkeypatch.setattr(runner.ResultStore, "load", lambda self, spec: pytest.fail("read again"))
    got = runner.execute(specs, toy_run, tmp_path, progress=False, finished=finished)
    assert [r["key"] for r in got] == [runner.run_key(s) for s in specs] and got[0] == finished[got[0]["key"]]
