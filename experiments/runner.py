"""Run many independent experiment runs, survive kills, and scale out.

An experiment is a list of *run specs*: frozen dataclasses whose fields say everything a run needs. A
module-level *run function* ``fn(spec) -> dict`` turns one spec into a JSON-ready result; it must be a
pure function of the spec (every seed derived from it with :func:`seed_sequence`), so that the same spec
gives the same result on any backend, in any process, in any order.

:func:`execute` runs the specs that have no result yet and writes one file per finished run under
``<out>/runs/<key>.json``, atomically (:func:`experiments.files.atomic_write_bytes`: temp file +
``os.replace``), from the driver process. A kill at any moment therefore loses at most the runs in flight,
and a rerun with the same ``--out`` skips every run whose file is there and matches its spec. Backends:
``"process"`` (a local process pool, the default; one worker runs in-process) and ``"ray"``
(``ray.init(address=...)``; an optional extra). Both call the same run function and give the same records.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments import ray_watchdog
from experiments.files import atomic_write_text, json_ready

BACKENDS = ("process", "ray")
RunFn = Callable[[Any], dict]


# ------------------------------------------------------------------------------------------- keys and seeds
def spec_dict(spec: Any) -> dict[str, Any]:
    """The spec as a JSON-ready dict (tuples become lists)."""
    if not dataclasses.is_dataclass(spec) or isinstance(spec, type):
        raise ValueError(f"a run spec must be a dataclass instance, got {type(spec).__name__}")
    return json.loads(json.dumps(dataclasses.asdict(spec), sort_keys=True))


def _digest(material: Any) -> bytes:
    return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).digest()


def run_key(spec: Any) -> str:
    """A deterministic, file-name-safe key: the spec's ``label`` (if it has one) plus a hash of its fields."""
    label = getattr(spec, "label", None)
    label = label() if callable(label) else label
    h = _digest(spec_dict(spec)).hex()[:12]
    if not label:
        return h
    safe = "".join(c if c.isalnum() or c in "-_.=" else "-" for c in str(label))
    return f"{safe}-{h}"


def seed_sequence(*material: Any) -> np.random.SeedSequence:
    """A ``SeedSequence`` whose entropy is a hash of ``material`` (JSON-serialisable parts of a run key)."""
    return np.random.SeedSequence(int.from_bytes(_digest(list(material))[:16], "little"))


def derive_seeds(*material: Any, n: int) -> list[int]:
    """``n`` independent 32-bit seeds derived from ``material`` with :func:`seed_sequence`."""
    return [int(s.generate_state(1)[0]) for s in seed_sequence(*material).spawn(n)]


# ---------------------------------------------------------------------------------------- result store
def _content_sha256(record: Mapping[str, Any]) -> str:
    """SHA-256 of a record's canonical JSON without its own ``sha256`` field."""
    body = {k: v for k, v in record.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, allow_nan=False).encode()).hexdigest()


def _checksum_tail(sha: Any) -> str:
    """How :meth:`ResultStore.save` ends a record's file: the checksum as the last key of its JSON object."""
    return f', "sha256": "{sha}"}}\n'


def _intact(text: str, record: Mapping[str, Any]) -> bool:
    """Whether ``record`` (read from ``text``) carries the checksum of its content. A file as
    :meth:`ResultStore.save` writes it is the content's canonical JSON with the checksum appended as its
    last key, so the checksum is checked over the file's own text; any other layout is dumped again
    (:func:`_content_sha256`: a run's ~0.5 MB of rows, ~10x the time)."""
    sha = record.get("sha256")
    tail = _checksum_tail(sha)
    if isinstance(sha, str) and text.endswith(tail):
        if hashlib.sha256((text[:-len(tail)] + "}").encode()).hexdigest() == sha:
            return True
    return sha == _content_sha256(record)


class ResultStore:
    """One JSON file per finished run under ``<out>/runs/``; a file counts only if it matches its spec.

    Every file carries the SHA-256 of its own content: a file that was edited, truncated or written by
    an older version without the checksum does not count, and its run is done again.
    """

    def __init__(self, out_dir: str | Path, provenance: Mapping[str, Any] | None = None) -> None:
        self.out_dir = Path(out_dir)
        self.runs_dir = self.out_dir / "runs"
        self.provenance = json_ready(dict(provenance or {}))  # stamped on every record saved

    def path(self, key: str) -> Path:
        return self.runs_dir / f"{key}.json"

    def load(self, spec: Any) -> dict | None:
        """The finished record of ``spec``, or ``None`` if absent, unreadable or made by another spec."""
        key = run_key(spec)
        try:
            text = self.path(key).read_text(encoding="utf-8")
            record = json.loads(text)
        except (OSError, ValueError):
            return None
        if not isinstance(record, dict) or record.get("key") != key or record.get("spec") != spec_dict(spec):
            return None
        if "result" not in record or not _intact(text, record):
            return None
        return record

    def finished(self, specs: Iterable[Any]) -> dict[str, dict]:
        """The finished records of ``specs`` by run key (those :meth:`load` finds)."""
        records = {}
        for spec in specs:
            rec = self.load(spec)
            if rec is not None:
                records[rec["key"]] = rec
        return records

    def save(self, spec: Any, result: dict, elapsed_s: float) -> dict:
        """Write the record of a finished run, with the store's provenance (e.g. the code revision)."""
        record = {"key": run_key(spec), "spec": spec_dict(spec), "result": json_ready(result),
                  "elapsed_s": round(float(elapsed_s), 3), "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
                  "provenance": self.provenance}
        # the record as a resumed run will read it back (keys sorted), so that fresh and resumed runs give
        # the same tables with the same column order
        text = json.dumps(record, sort_keys=True, allow_nan=False)
        record = json.loads(text)
        # = _content_sha256(record): plain JSON dumps to the same text again after a round trip
        record["sha256"] = sha = hashlib.sha256(text.encode()).hexdigest()
        # written as the text already dumped, the checksum appended as its last key (one line: an indented
        # dump runs json's Python encoder, ~3x slower on a run's ~0.5 MB of rows)
        atomic_write_text(self.path(record["key"]), text[:-1] + _checksum_tail(sha))
        return record


# ---------------------------------------------------------------------------------------- execution
@dataclass(frozen=True)
class Batching:
    """How a study flies several runs as one unit of work.

    ``key(spec)`` says which runs may share a unit (equal keys; ``None``: the run goes alone through the run
    function); ``fn(specs)`` returns the results of a unit's specs, in order, each the result the run
    function gives that spec alone; a unit holds at most ``size`` specs. Units are what the backends ship:
    a killed study loses the units in flight, never a finished run (results are saved run by run).
    """

    key: Callable[[Any], Any]
    fn: Callable[[list], list]
    size: int = 64


def _timed_call(fn: RunFn, unit: Sequence[Any], batch_fn: Callable[[list], list] | None = None
                ) -> tuple[list[dict], float]:
    """Run one unit -- ``fn(spec)`` of its single spec, or ``batch_fn(specs)`` -- and time it; module level so
    that process pools and Ray can ship it."""
    t0 = time.perf_counter()
    results = [fn(unit[0])] if batch_fn is None else list(batch_fn(list(unit)))
    if len(results) != len(unit):
        raise TypeError(f"a batch of {len(unit)} runs returned {len(results)} results")
    for result in results:
        if not isinstance(result, dict):
            raise TypeError(f"run function must return a dict, got {type(result).__name__}")
    return results, time.perf_counter() - t0


def units_of(specs: Sequence[Any], batching: Batching | None, workers: int = 1) -> list[tuple[list, bool]]:
    """The units of work of ``specs``: ``(specs, batched)``. Runs with one :class:`Batching` key form units of
    at most ``size`` runs, split further so that there are at least ``workers`` units when the runs allow;
    the rest go one by one."""
    if batching is None:
        return [([s], False) for s in specs]
    groups: dict[Any, list] = {}
    alone = []
    for s in specs:
        k = batching.key(s)
        if k is None:
            alone.append(([s], False))
        else:
            groups.setdefault(k, []).append(s)
    chunks = []
    for group in groups.values():
        parts = -(-len(group) // batching.size)
        chunks += [group[i::parts] for i in range(parts)]
    while len(chunks) + len(alone) < workers:
        big = max(range(len(chunks)), key=lambda i: len(chunks[i]), default=None)
        if big is None or len(chunks[big]) < 2:
            break
        group = chunks.pop(big)
        chunks += [group[0::2], group[1::2]]
    return [(c, True) for c in chunks] + alone


def _progress(total: int, initial: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="run", disable=not enabled, dynamic_ncols=True,
                smoothing=0.1)


def execute(specs: Sequence[Any], fn: RunFn, out_dir: str | Path, *, workers: int = 1,
            backend: str = "process", address: str | None = None, desc: str = "runs",
            progress: bool = True, provenance: Mapping[str, Any] | None = None,
            batching: Batching | None = None, finished: Mapping[str, dict] | None = None) -> list[dict]:
    """Run every spec without a finished result; return all records in the order of ``specs``.

    ``workers`` bounds the local process pool (1 runs in this process) or the local Ray instance's CPUs
    (ignored when ``address`` joins an existing cluster). Finished runs are saved as they complete, each
    with ``provenance`` (say, the git revision) so that a report can tell when resumed runs mix code
    versions: a run's key depends on its spec only. With ``batching`` the runs it keys fly in units of
    several runs (:class:`Batching`); each run's record is what ``fn`` alone gives it, but for the measured
    seconds (a unit's are shared out over its runs). ``finished`` (run key -> record) are the records the
    caller already read from this store (:meth:`ResultStore.finished`), not read again.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    keys = [run_key(s) for s in specs]
    if len(set(keys)) != len(keys):
        raise ValueError("two run specs have the same key; every run must differ in some field")
    store = ResultStore(out_dir, provenance)
    records = dict(finished) if finished is not None else store.finished(specs)
    todo = [s for s, k in zip(specs, keys) if k not in records]
    units = units_of(todo, batching, workers if backend == "process" else max(workers, 1))
    batch_fn = None if batching is None else batching.fn
    bar = _progress(len(specs), len(specs) - len(todo), desc, progress)
    try:
        if not todo:
            pass
        elif backend == "ray":
            _run_ray(units, fn, batch_fn, store, records, bar, workers, address)
        elif workers == 1 or len(units) == 1:
            for unit, batched in units:
                results, dt = _timed_call(fn, unit, batch_fn if batched else None)
                _save(store, records, unit, results, dt, bar)
        else:
            _run_pool(units, fn, batch_fn, store, records, bar, workers)
    finally:
        bar.close()
    return [records[k] for k in keys]


def _save(store: ResultStore, records: dict, unit: Sequence[Any], results: list[dict], dt: float, bar) -> None:
    for spec, result in zip(unit, results):
        records[run_key(spec)] = store.save(spec, result, dt / len(unit))
    bar.update(len(unit))


def _exit_with_parent(parent: int) -> None:
    """Pool-worker initializer: leave when the driver dies (a SIGKILLed driver cannot stop its pool)."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def _run_pool(units: list, fn: RunFn, batch_fn, store: ResultStore, records: dict, bar, workers: int) -> None:
    ctx = multiprocessing.get_context("spawn")  # no inherited threads or torch state from the driver
    pool = ProcessPoolExecutor(max_workers=min(workers, len(units)), mp_context=ctx,
                               initializer=_exit_with_parent, initargs=(os.getpid(),))
    pending: dict = {}  # bound before anything can fail, so the error path below reports the real error
    try:
        for unit, batched in units:  # a worker that dies now makes submit raise BrokenProcessPool: that is the error
            pending[pool.submit(_timed_call, fn, unit, batch_fn if batched else None)] = unit
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                unit = pending.pop(fut)
                results, dt = fut.result()
                _save(store, records, unit, results, dt, bar)
    except BaseException:
        for fut in list(pending):
            fut.cancel()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _run_ray(units: list, fn: RunFn, batch_fn, store: ResultStore, records: dict, bar, workers: int,
             address: str | None) -> None:
    try:
        import ray
    except ImportError as err:  # pragma: no cover - depends on the optional extra
        raise ImportError("--backend ray needs the optional extra: pip install -e '.[ray]'") from err
    started, watchdog = False, None
    old_term = None
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            # a local cluster is ours to clean up: SIGTERM unwinds to ray.shutdown() below, and a watchdog in its
            # own session SIGKILLs what is left when this process dies without unwinding (SIGKILL, a crash)
            watchdog = ray_watchdog.start()
            if threading.current_thread() is threading.main_thread():
                old_term = signal.signal(signal.SIGTERM, _raise_system_exit)
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    pending: dict = {}
    try:
        remote = ray.remote(num_cpus=1)(_timed_call)
        fn_ref = ray.put(fn)
        batch_ref = ray.put(batch_fn)
        pending = {remote.remote(fn_ref, unit, batch_ref if batched else None): unit for unit, batched in units}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                unit = pending.pop(ref)
                results, dt = ray.get(ref)
                _save(store, records, unit, results, dt, bar)
    except BaseException:
        for ref in list(pending):
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        if watchdog is not None:
            watchdog.kill()
            watchdog.wait()


def _raise_system_exit(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


# ---------------------------------------------------------------------------------------- tidy tables
def collect_tables(records: Iterable[Mapping[str, Any]],
                   spec_columns: Sequence[str]) -> dict[str, list[dict]]:
    """Concatenate every record's ``result["tables"][name]`` rows, each prefixed with ``spec_columns``.

    A run function returns its tidy rows as ``{"tables": {"periods": [{...}, ...], ...}}``; this puts the
    run's identifying fields (strategy, density, seed, ...) in front of each row and joins all runs.
    """
    out: dict[str, list[dict]] = {}
    for rec in records:
        spec = rec["spec"]
        head = {c: spec[c] for c in spec_columns}
        for name, rows in rec["result"].get("tables", {}).items():
            dest = out.setdefault(name, [])
            dest.extend({**head, **row} for row in rows)
    return out

