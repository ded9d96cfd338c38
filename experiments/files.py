"""Files a study writes whole or not at all, and the plain values they hold.

Every table, record and figure of a run directory is written through a temp file in its folder, fsynced and
moved into place (:func:`atomic_write_bytes`): a reader, or a rerun after a kill, sees the old file or the
whole new one, never a part. :func:`json_ready` turns numpy scalars and arrays into the plain values JSON
holds (non-finite floats as ``None``); a CSV cell of a non-finite float is empty.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()  # what open() would have given the file


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temp file in the same folder, fsync and ``os.replace``.

    A reader (or a rerun) sees the old file or the whole new one, never a part.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """UTF-8 text through :func:`atomic_write_bytes`."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON, atomically; NaN is written as ``null``."""
    return atomic_write_text(path, json.dumps(json_ready(obj), indent=1, sort_keys=True) + "\n")


def atomic_write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]],
                     fieldnames: Sequence[str] | None = None) -> Path:
    """Write ``rows`` (dicts) as a CSV with a header, atomically; columns: union of keys, in order seen."""
    if fieldnames is None:
        seen: dict[str, None] = {}
        for row in rows:
            for k in row:
                seen.setdefault(k, None)
        fieldnames = list(seen)
    fieldnames = list(fieldnames)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(fieldnames)
    writer.writerows(list(map(_csv_cell, map(row.get, fieldnames))) for row in rows)
    return atomic_write_text(path, buf.getvalue())


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Read a CSV written by :func:`atomic_write_csv` (all cells as strings)."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _csv_cell(v: Any) -> Any:
    t = type(v)
    if t is str or t is int:  # most cells: written as they are
        return v
    if t is float:
        return v if math.isfinite(v) else ""
    if v is None:
        return ""
    if isinstance(v, float) and not np.isfinite(v):
        return ""
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v)
    return v


def json_ready(x: Any) -> Any:
    """``x`` with numpy scalars/arrays made plain and non-finite floats made ``None`` (what JSON can hold)."""
    t = type(x)
    if t is str or t is int or t is bool or x is None:  # the plain cells of a run's rows, first
        return x
    if t is float:
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    return x
