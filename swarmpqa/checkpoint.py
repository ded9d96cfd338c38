"""Transactional checkpoint files: named arrays plus JSON metadata in one file under one checksum.

Every learner of the project (the layered Q-learner, DQN, the SB3 adapter) saves through this module,
so all of them share the same guarantees:

* **No code runs on load.** The file holds raw array bytes and JSON only; nothing is unpickled.
  Array dtypes come from an allow-list of plain numeric types (no object arrays).
* **One checksum over every byte that is read.** The SHA-256 on the second line covers the header and
  all array bytes; a flipped bit anywhere, a truncated file or trailing garbage is a ``ValueError``.
* **Saves that a kill cannot break, and no temporary files.** A checkpoint is a folder with two slot
  files, ``<stem>.0.ckpt`` and ``<stem>.1.ckpt``, each a whole checkpoint with a sequence number. A
  save writes the complete new checkpoint into an unnamed file (``O_TMPFILE``), flushes it to disk,
  and only then replaces the *older* slot with it (unlink, then link the finished file under the
  slot's name); the newer slot, the previous checkpoint, is not touched. A load reads both slots and
  returns the intact one with the higher sequence number. A kill at any moment therefore leaves the
  previous checkpoint or the new one, and never a temporary file (where the file system has no
  ``O_TMPFILE`` the slot is written in place: a killed save leaves that slot corrupt, which the load
  reports in a warning and skips, and the next save rewrites). One writer per folder at a time.

File layout of a slot (all of it but the magic line is covered by the checksum)::

    swarmpqa-checkpoint/1\\n
    <sha256 of everything below, 64 hex digits>\\n
    <header length in bytes, decimal>\\n
    <header: JSON {"kind", "sequence", "meta": {...}, "arrays": [{"name", "dtype", "shape", "offset", "nbytes"}]}>
    <array bytes, C order, back to back>

:func:`write_checkpoint` / :func:`read_checkpoint` are the two entry points; a caller validates the
returned metadata and arrays against its own object before it changes anything.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

MAGIC = b"swarmpqa-checkpoint/1\n"
DTYPES = ("bool", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64", "float16",
          "float32", "float64")
MAX_HEADER = 64 * 2**20  # a header larger than this is not one of ours
MAX_FILE = 2**32  # 4 GiB: a Q-table is at most 3 GiB; a larger slot file is not read at all


def slot_paths(folder: str | Path, stem: str) -> tuple[Path, Path]:
    """The two slot files of checkpoint ``stem`` in ``folder``."""
    folder = Path(folder)
    return folder / f"{stem}.0.ckpt", folder / f"{stem}.1.ckpt"


def _encode(kind: str, sequence: int, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> list[bytes]:
    entries, blobs, offset = [], [], 0
    for name, arr in arrays.items():
        a = np.asarray(arr)  # (not ascontiguousarray: it makes 0-d arrays 1-d)
        if a.dtype.name not in DTYPES:
            raise ValueError(f"checkpoint array {name!r} has dtype {a.dtype}; allowed: {DTYPES}")
        blob = a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes(order="C")
        entries.append({"name": str(name), "dtype": a.dtype.name, "shape": list(a.shape), "offset": offset,
                        "nbytes": len(blob)})
        blobs.append(blob)
        offset += len(blob)
    try:
        header = json.dumps({"kind": kind, "sequence": sequence, "meta": meta, "arrays": entries},
                            sort_keys=True, allow_nan=False).encode()
    except (TypeError, ValueError) as err:
        raise ValueError(f"checkpoint metadata must be plain finite JSON: {err}") from err
    body = [str(len(header)).encode() + b"\n", header, *blobs]
    digest = hashlib.sha256()
    for part in body:
        digest.update(part)
    return [MAGIC, digest.hexdigest().encode() + b"\n", *body]


def _sequence(path: Path) -> int:
    """The sequence number of an intact slot (checksum verified), -1 where absent or damaged."""
    try:
        if not path.is_file() or path.stat().st_size > MAX_FILE:
            return -1
        data = path.read_bytes()
    except OSError:
        return -1
    line, _, body = data[len(MAGIC):].partition(b"\n")
    if not data.startswith(MAGIC) or hashlib.sha256(body).hexdigest().encode() != line:
        return -1
    size, _, rest = body.partition(b"\n")
    try:
        seq = json.loads(rest[:int(size)]).get("sequence")
    except (ValueError, AttributeError):
        return -1
    return seq if isinstance(seq, int) and not isinstance(seq, bool) and seq >= 0 else -1


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_checkpoint(folder: str | Path, stem: str, kind: str, meta: Mapping[str, Any],
                     arrays: Mapping[str, np.ndarray]) -> Path:
    """Save ``meta`` (plain JSON) and ``arrays`` as the newest checkpoint ``stem`` in ``folder``.

    Replaces the older of the two slots (see the module docstring) and returns its path.
    """
    folder = Path(folder)
    slots = slot_paths(folder, stem)
    _check_location(folder, slots)
    seqs = [_sequence(p) for p in slots]
    target = slots[0] if seqs[0] <= seqs[1] else slots[1]
    parts = _encode(kind, max(seqs) + 1, meta, arrays)  # everything is encoded before the disk is touched
    if not _write_unnamed(folder, target, parts):
        with open(target, "wb") as fh:  # no O_TMPFILE here: the older slot is rewritten in place
            _write_parts(fh, parts)
    _fsync_folder(folder)
    return target


def _check_location(folder: Path, slots: tuple[Path, Path]) -> None:
    """Make ``folder`` and check that both slots can be files there, before anything is encoded or written:
    ``ValueError`` naming the path where something else is in the way, ``OSError`` naming it where the
    system refuses."""
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"checkpoint folder {folder} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OSError(err.errno, f"cannot create the checkpoint folder {folder}: {err.strerror or err}") from None
    for slot in slots:
        if slot.exists() and not slot.is_file():
            raise ValueError(f"checkpoint slot {slot} exists and is not a file (a folder?): move it away")
    if not os.access(folder, os.W_OK):
        raise OSError(errno.EACCES, f"cannot write into the checkpoint folder {folder}: permission denied")


def _write_parts(fh: Any, parts: list[bytes]) -> None:
    for part in parts:
        fh.write(part)
    fh.flush()
    os.fsync(fh.fileno())


def _write_unnamed(folder: Path, target: Path, parts: list[bytes]) -> bool:
    """Write ``parts`` into an unnamed file in ``folder``, then make it ``target``.

    The file gets its name only once it is complete and on disk (``linkat`` through ``/proc/self/fd``;
    ``os.link`` follows that link only when given a directory fd). Returns ``False``, with nothing on
    disk changed, where the system cannot do this.
    """
    try:
        fd = os.open(folder, os.O_TMPFILE | os.O_WRONLY, 0o644)
    except (AttributeError, OSError):
        return False
    with os.fdopen(fd, "wb") as fh:
        _write_parts(fh, parts)
        try:
            proc = os.open("/proc/self/fd", os.O_RDONLY)
        except OSError:
            return False  # the unnamed file vanishes when closed
        try:
            target.unlink(missing_ok=True)
            os.link(str(fh.fileno()), target, src_dir_fd=proc, follow_symlinks=True)
        finally:
            os.close(proc)
    return True


def _read_slot(path: Path, kind: str) -> tuple[int, dict[str, Any], dict[str, np.ndarray]]:
    """A slot's sequence number, meta and arrays, every byte checked (size, magic, checksum, header,
    the arrays' layout) before anything is trusted; any flaw is a ``ValueError`` naming the file."""
    path = Path(path)
    where = str(path)
    body = _checked_body(path, where)
    size, sep, rest = body.partition(b"\n")
    if not sep or not size.isdigit() or int(size) > min(len(rest), MAX_HEADER):
        raise ValueError(f"{where!r} is corrupt: bad header length")
    n = int(size)
    try:  # the parser's own recursion limit bounds the nesting (a deep one raises RecursionError)
        header = json.loads(rest[:n])
    except (ValueError, RecursionError) as err:
        raise ValueError(f"{where!r} is corrupt: unreadable header: {err}") from err
    if not isinstance(header, dict) or header.get("kind") != kind:
        got = header.get("kind") if isinstance(header, dict) else type(header).__name__
        raise ValueError(f"{where!r} holds a {got!r} checkpoint, expected {kind!r}")
    meta, entries, seq = header.get("meta"), header.get("arrays"), header.get("sequence")
    if not isinstance(meta, dict) or not isinstance(entries, list) or type(seq) is not int or seq < 0:
        raise ValueError(f"{where!r} is corrupt: header without sequence (an int >= 0), meta or arrays")
    return seq, meta, _read_arrays(memoryview(rest)[n:], entries, where)


def _checked_body(path: Path, where: str) -> bytes:
    """The bytes after a slot's magic and checksum lines, once the file is a bounded regular file that
    starts with the magic and whose content matches its checksum."""
    try:
        if not path.is_file():
            raise ValueError(f"checkpoint slot {where!r} is not a file")
        size = path.stat().st_size
        if size > MAX_FILE:
            raise ValueError(f"checkpoint slot {where!r} holds {size:,} bytes, more than any checkpoint "
                             f"({MAX_FILE:,}): not read")
        data = path.read_bytes()
    except OSError as err:
        raise ValueError(f"cannot read checkpoint {where!r}: {err}") from err
    if not data.startswith(MAGIC):
        raise ValueError(f"{where!r} is not a swarmpqa checkpoint (no {MAGIC[:-1].decode()!r} line)")
    line, sep, body = data[len(MAGIC):].partition(b"\n")
    if not sep or len(line) != 64:
        raise ValueError(f"{where!r} is corrupt: no checksum line")
    if hashlib.sha256(body).hexdigest().encode() != line:
        raise ValueError(f"{where!r} is corrupt: its content does not match its checksum")
    return body


def _read_arrays(blob: memoryview, entries: list, where: str) -> dict[str, np.ndarray]:
    """The arrays the header's ``entries`` declare, each checked (known dtype, a shape that fits the data,
    offsets that tile ``blob`` exactly) before its bytes are copied out."""
    arrays: dict[str, np.ndarray] = {}
    offset = 0
    for e in entries:
        arrays_name = e.get("name") if isinstance(e, dict) else None
        try:
            name, dtype, shape = str(e["name"]), e["dtype"], tuple(e["shape"])
            if dtype not in DTYPES or not all(type(d) is int and d >= 0 for d in shape) or name in arrays \
                    or len(shape) > 32:
                raise ValueError("bad dtype, shape or repeated name")
            count = 1
            for d in shape:  # Python ints: a declared shape cannot overflow, and must fit the data
                count *= d
                if count * np.dtype(dtype).itemsize > len(blob):
                    raise ValueError(f"shape {list(shape)} is larger than the file's data")
            nbytes = count * np.dtype(dtype).itemsize
            if e["offset"] != offset or e["nbytes"] != nbytes or offset + nbytes > len(blob):
                raise ValueError("offsets do not tile the data")
        except (KeyError, TypeError, ValueError, OverflowError) as err:
            raise ValueError(f"{where!r} is corrupt: bad entry for array {arrays_name!r}: {err}") from err
        arr = np.frombuffer(blob[offset:offset + nbytes], dtype=np.dtype(dtype).newbyteorder("<"))
        arrays[name] = arr.astype(np.dtype(dtype), copy=True).reshape(shape)
        offset += nbytes
    if offset != len(blob):
        raise ValueError(f"{where!r} is corrupt: {len(blob) - offset} bytes after the last array")
    return arrays


def fingerprint(folder: str | Path) -> str:
    """SHA-256 over the names and bytes of every checkpoint slot file (``*.ckpt``) in ``folder``: it
    changes whenever a save there does. ``ValueError`` when the folder holds none."""
    files = sorted(Path(folder).glob("*.ckpt")) if Path(folder).is_dir() else []
    if not files:
        raise ValueError(f"{str(folder)!r} holds no checkpoint (no *.ckpt files)")
    digest = hashlib.sha256()
    for f in files:
        digest.update(f.name.encode() + b"\n")
        digest.update(hashlib.sha256(f.read_bytes()).digest())
    return digest.hexdigest()


def read_checkpoint(folder: str | Path, stem: str, kind: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(meta, arrays)`` of the newest intact checkpoint ``stem`` in ``folder``.

    ``kind`` must match what the file says it holds (e.g. ``"swarmpqa.layered_q/2"``). A slot that is
    present but not intact is skipped with a warning; ``ValueError`` when no slot is intact.
    """
    found, errors = [], []
    for path in slot_paths(folder, stem):
        if not path.exists():
            continue
        try:
            found.append(_read_slot(path, kind))
        except ValueError as err:
            errors.append(str(err))
    if not found:
        detail = "; ".join(errors) if errors else f"no {stem}.0.ckpt or {stem}.1.ckpt there"
        raise ValueError(f"no intact checkpoint {stem!r} under {str(folder)!r}: {detail}")
    seq, meta, arrays = max(found, key=lambda t: t[0])
    if errors:
        warnings.warn(f"skipped a damaged checkpoint slot, loading sequence {seq}: {'; '.join(errors)}",
                      stacklevel=3)
    return meta, arrays
