"""Checkpoint files: exact round trips, every byte under the checksum, no code run on load, and saves
that a SIGKILL at a random moment cannot break (the previous or the new checkpoint always loads, and
no temporary file is left behind)."""

from __future__ import annotations

import os
import pickle
import signal
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from swarmpqa import parallel_env
from swarmpqa.checkpoint import DTYPES, read_checkpoint, slot_paths, write_checkpoint
from swarmpqa.learning import make_layered_pqa

KILLS = int(os.environ.get("SWARMPQA_KILLS", "25"))  # per learner; the reliability figure used 120


def test_round_trip_of_every_dtype_and_shape(tmp_path):
    arrays = {f"a.{d}": (np.arange(6) % 2 if d == "bool" else np.arange(6)).astype(d).reshape(2, 3) for d in DTYPES}
    arrays |= {"scalar": np.float32(2.5) * np.ones((), np.float32), "empty": np.zeros((0, 4)),
               "strided": np.arange(20.0).reshape(4, 5)[:, ::2], "big_endian": np.arange(3, dtype=">i4")}
    write_checkpoint(tmp_path, "x", "test/1", {"k": [1, "two", None]}, arrays)
    meta, got = read_checkpoint(tmp_path, "x", "test/1")
    assert meta == {"k": [1, "two", None]} and set(got) == set(arrays)
    for k, v in arrays.items():
        assert got[k].shape == v.shape and np.array_equal(got[k], v)
    with pytest.raises(ValueError, match="dtype object"):
        write_checkpoint(tmp_path, "x", "test/1", {}, {"o": np.array([{}], dtype=object)})
    with pytest.raises(ValueError, match="plain finite JSON"):
        write_checkpoint(tmp_path, "x", "test/1", {"nan": float("nan")}, {})
    with pytest.raises(ValueError, match="'test/1' checkpoint, expected 'other/1'"):
        read_checkpoint(tmp_path, "x", "other/1")


def test_saves_alternate_slots_and_a_damaged_newest_slot_falls_back_with_a_warning(tmp_path):
    for v in range(3):
        write_checkpoint(tmp_path, "x", "t/1", {"v": v}, {"a": np.full(4, v)})
    assert read_checkpoint(tmp_path, "x", "t/1")[0] == {"v": 2}
    newest = slot_paths(tmp_path, "x")[0]  # versions 0, 1, 2 went to slots 0, 1, 0
    data = bytearray(newest.read_bytes())
    data[-3] ^= 0x10
    newest.write_bytes(bytes(data))
    with pytest.warns(UserWarning, match="damaged checkpoint slot"):
        assert read_checkpoint(tmp_path, "x", "t/1")[0] == {"v": 1}
    write_checkpoint(tmp_path, "x", "t/1", {"v": 3}, {"a": np.zeros(1)})  # replaces the damaged slot
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_checkpoint(tmp_path, "x", "t/1")[0] == {"v": 3}


def test_truncation_and_trailing_bytes_are_caught(tmp_path):
    write_checkpoint(tmp_path, "x", "t/1", {}, {"a": np.arange(100.0)})
    slot = slot_paths(tmp_path, "x")[0]
    good = slot.read_bytes()
    for bad in (good[:-1], good + b"\0", good[:30], b""):
        slot.write_bytes(bad)
        with pytest.raises(ValueError, match="no intact checkpoint"):
            read_checkpoint(tmp_path, "x", "t/1")


# ------------------------------------------------------------------------------------------ crafted payloads
class Payload:
    """Unpickling this creates the marker file: proof that a loader ran code from a file."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def _plant(folder: Path, names: list[str], payload: bytes) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / n).write_bytes(payload)


def test_no_loader_runs_code_from_a_crafted_file(tmp_path):
    marker = tmp_path / "ran"
    payload = pickle.dumps(Payload(marker))
    pickle.loads(payload)  # the payload works...
    assert marker.exists()
    marker.unlink()
    env = parallel_env(n_agents=2, max_steps=20)
    layered = make_layered_pqa(env, seed=0)
    legacy_npz = tmp_path / "obj.npz"
    np.savez(legacy_npz, **{"behaviours.q": np.array([Payload(marker)], dtype=object)})
    attempts = []
    _plant(tmp_path / "layered", ["layered_q.0.ckpt", "layered_q.1.ckpt", "layered_q.json"], payload)
    (tmp_path / "layered" / "layered_q.npz").write_bytes(legacy_npz.read_bytes())
    attempts.append(lambda: layered.load(tmp_path / "layered"))
    # a payload inside a header with a valid checksum is JSON: inert
    write_checkpoint(tmp_path / "inert", "layered_q", "swarmpqa.layered_q/2", {"__reduce__": payload.hex()}, {})
    attempts.append(lambda: layered.load(tmp_path / "inert"))
    torch = pytest.importorskip("torch")
    from policies.dqn import make as make_dqn

    dqn = make_dqn(env, seed=0, hidden=(8,))
    _plant(tmp_path / "dqn", ["dqn.0.ckpt", "dqn.1.ckpt"], payload)
    torch.save(Payload(marker), tmp_path / "dqn" / "dqn.pt")  # the old file name, a torch pickle
    attempts.append(lambda: dqn.load(tmp_path / "dqn"))
    try:
        from policies.sb3 import load_sb3_policy
        from swarmpqa.policy import make_policy
    except ImportError:
        load_sb3_policy = None
    if load_sb3_policy is not None:
        _plant(tmp_path / "sb3", ["sb3_policy.0.ckpt", "sb3_policy.1.ckpt"], payload)
        torch.save(Payload(marker), tmp_path / "sb3" / "sb3_policy.zip")  # the old weights-and-pickle file
        attempts.append(lambda: load_sb3_policy(tmp_path / "sb3"))
        attempts.append(lambda: make_policy("sb3_ppo", env, path=tmp_path / "sb3" / "sb3_policy.zip"))
        attempts.append(lambda: make_policy("sb3_ppo", env, path=legacy_npz))
    for attempt in attempts:
        with pytest.raises(ValueError):
            attempt()
        assert not marker.exists()


# ------------------------------------------------------------------------------------------ kills during saves
def _kill_saves(folder: Path, stem: str, save, load, kills: int, seed: int) -> dict[str, int]:
    """SIGKILL a forked child that keeps saving versions 1, 2, ... at random moments; after every kill the
    checkpoint must load and hold the last version the child finished or the one it was writing, and
    the folder must hold nothing but slot files."""
    rng = np.random.default_rng(seed)
    save(0)
    last = 0
    t0 = time.perf_counter()
    save(0)
    per_save = time.perf_counter() - t0
    counts = {"kills": 0, "previous": 0, "new": 0, "mid_first_save": 0}
    for _ in range(kills):
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: save forever, reporting each finished version
            try:
                os.close(r)
                v = last + 1
                while True:
                    save(v)
                    os.write(w, f"{v}\n".encode())
                    v += 1
            finally:
                os._exit(0)
        os.close(w)
        time.sleep(rng.uniform(0, 3 * per_save + 0.002))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        with os.fdopen(r) as fh:
            done = [int(x) for x in fh.read().split()]
        finished = done[-1] if done else last
        got = load()
        assert got in (finished, finished + 1), (got, finished)
        counts["previous" if got == finished else "new"] += 1
        counts["mid_first_save"] += not done
        counts["kills"] += 1
        assert {p.name for p in folder.iterdir()} <= {p.name for p in slot_paths(folder, stem)}
        last = got
    return counts


def test_layered_saves_survive_kills(tmp_path):
    env = parallel_env(n_agents=8, max_steps=20)
    agent, other = make_layered_pqa(env, seed=0), make_layered_pqa(env, seed=1)
    folder = tmp_path / "ck"

    def save(v):
        agent.qtable.q[0, 0, 0] = v
        agent.save(folder)

    def load():
        other.load(folder)
        return int(other.qtable.q[0, 0, 0])

    counts = _kill_saves(folder, "layered_q", save, load, KILLS, seed=0)
    sizes = [p.stat().st_size for p in slot_paths(folder, "layered_q") if p.exists()]  # a kill may leave one slot
    print("layered", counts, f"{max(sizes) / 1e6:.1f} MB per checkpoint")
    assert counts["kills"] == KILLS


def test_dqn_saves_survive_kills(tmp_path):
    torch = pytest.importorskip("torch")
    from policies.dqn import make as make_dqn

    env = parallel_env(n_agents=4, max_steps=20)
    policy, other = make_dqn(env, seed=0), make_dqn(env, seed=1)
    folder = tmp_path / "ck"
    bias = policy.learners[0].net.body[0].bias

    def save(v):
        with torch.no_grad():
            bias[0] = v
        policy.save(folder)

    def load():
        other.load(folder)
        return int(other.learners[0].net.body[0].bias[0].item())

    counts = _kill_saves(folder, "dqn", save, load, KILLS, seed=1)
    print("dqn", counts)
    assert counts["kills"] == KILLS


def test_sb3_saves_survive_kills(tmp_path):
    torch = pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from policies.sb3 import load_sb3_policy
    from swarmpqa.policy import make_policy

    env = parallel_env(n_agents=4, max_steps=20)
    policy = make_policy("sb3_ppo", env, seed=0)
    folder = tmp_path / "ck"
    bias = policy.policy.action_net.bias

    def save(v):
        with torch.no_grad():
            bias[0] = v
        policy.save(folder)

    def load():
        return int(load_sb3_policy(folder).action_net.bias[0].item())

    counts = _kill_saves(folder, "sb3_policy", save, load, KILLS, seed=2)
    print("sb3", counts)
    assert counts["kills"] == KILLS


# ------------------------------------------------------------------------------------------ crafted headers
def _forge(slot: Path, header: bytes, blob: bytes = b"") -> None:
    """Write a slot with ``header`` and ``blob`` under a valid checksum (as an attacker who rewrites both would)."""
    import hashlib

    body = str(len(header)).encode() + b"\n" + header + blob
    slot.write_bytes(b"swarmpqa-checkpoint/1\n" + hashlib.sha256(body).hexdigest().encode() + b"\n" + body)


def _header(**changes) -> bytes:
    import json

    h = {"kind": "t/1", "sequence": 1, "meta": {}, "arrays": [{"name": "a", "dtype": "float64", "shape": [2],
                                                              "offset": 0, "nbytes": 16}]}
    h.update(changes)
    return json.dumps(h).encode()


@pytest.mark.parametrize("header", [
    _header(arrays=[{"name": "a", "dtype": "float64", "shape": [10**30], "offset": 0, "nbytes": 16}]),
    _header(arrays=[{"name": "a", "dtype": "float64", "shape": [2**40, 2**40], "offset": 0, "nbytes": 16}]),
    _header(arrays=[{"name": "a", "dtype": "float64", "shape": [True, 2], "offset": 0, "nbytes": 16}]),
    _header(sequence=-5), _header(sequence=True), _header(sequence=1.5),
    b"[" * 200_000 + b"]" * 200_000, b'{"kind": "t/1", "sequence": ' + b"9" * 5000 + b"}",
])
def test_crafted_headers_are_value_errors(tmp_path, header):
    slot = slot_paths(tmp_path, "x")[0]
    tmp_path.mkdir(exist_ok=True)
    _forge(slot, header, np.zeros(2).tobytes())
    with pytest.raises(ValueError, match="no intact checkpoint"):
        read_checkpoint(tmp_path, "x", "t/1")


def test_a_huge_slot_file_is_not_read_and_a_slot_that_is_a_folder_is_named(tmp_path):
    slot = slot_paths(tmp_path, "x")[0]
    with open(slot, "wb") as fh:  # sparse: nothing is written but the size
        fh.truncate(8 * 2**30)
    with pytest.raises(ValueError, match="more than any checkpoint"):
        read_checkpoint(tmp_path, "x", "t/1")
    slot.unlink()
    slot.mkdir()
    with pytest.raises(ValueError, match="is not a file"):
        read_checkpoint(tmp_path, "x", "t/1")


def test_fuzzed_headers_never_crash_the_loader(tmp_path):
    """Property: whatever a forged header holds (any JSON of the header's shape, mutated), the loader gives
    back the arrays or raises ValueError, nothing else."""
    import json

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    leaf = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), st.floats(allow_nan=False),
                     st.text(max_size=8))
    value = st.recursive(leaf, lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids,
                                                                                          max_size=3), max_leaves=10)
    entry = st.fixed_dictionaries({"name": value, "dtype": st.sampled_from(["float64", "int32", "bool", "x"]) | value,
                                   "shape": st.lists(st.integers(-3, 2**62), max_size=4) | value,
                                   "offset": st.integers(-1, 64) | value, "nbytes": st.integers(-1, 64) | value})
    header = st.fixed_dictionaries({"kind": st.just("t/1") | value, "sequence": st.integers(-3, 5) | value,
                                    "meta": st.dictionaries(st.text(max_size=4), value, max_size=3) | value,
                                    "arrays": st.lists(entry, max_size=3) | value})
    slot = slot_paths(tmp_path, "x")[0]

    @settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
    @given(header, st.binary(max_size=64))
    def check(h, blob):
        _forge(slot, json.dumps(h).encode(), blob)
        try:
            meta, arrays = read_checkpoint(tmp_path, "x", "t/1")
        except ValueError:
            return
        assert isinstance(meta, dict) and all(isinstance(a, np.ndarray) for a in arrays.values())

    check()


def test_a_bad_save_location_is_named_before_anything_is_written(tmp_path):
    arrays = {"a": np.zeros(3)}
    afile = tmp_path / "notes.txt"
    afile.write_text("keep")
    with pytest.raises(ValueError, match=r"checkpoint folder .*notes.txt is a file"):
        write_checkpoint(afile, "s", "k", {}, arrays)
    with pytest.raises(NotADirectoryError, match=r"cannot create the checkpoint folder .*notes.txt/sub"):
        write_checkpoint(afile / "sub", "s", "k", {}, arrays)
    assert afile.read_text() == "keep"
    folder = tmp_path / "ck"
    write_checkpoint(folder, "s", "k", {"n": 1}, arrays)
    slot_paths(folder, "s")[1].mkdir()  # a folder where the next save would go
    with pytest.raises(ValueError, match=r"checkpoint slot .*s.1.ckpt exists and is not a file"):
        write_checkpoint(folder, "s", "k", {"n": 2}, arrays)
    with pytest.warns(UserWarning, match="is not a file"):  # the load skips the folder, saying so
        assert read_checkpoint(folder, "s", "k")[0]["n"] == 1  # the saved one is still there
