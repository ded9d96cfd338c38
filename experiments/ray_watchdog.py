"""A watchdog that cleans up a local Ray cluster whose driver died without ``ray.shutdown()``.

Ray's processes (GCS, raylet, the dashboard and runtime-env agents, workers) outlive a driver that is
SIGKILLed, and the agents ignore SIGTERM. :func:`start` runs :func:`watch` in a separate process in its
own session; it remembers every process the driver starts and SIGKILLs those still alive once the
driver is gone. The experiment runner starts one for each local cluster it starts (and stops it after
a normal ``ray.shutdown()``). Linux only (reads ``/proc``); stdlib only, run by path.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time


def _stat(pid: int) -> tuple[str, int, str] | None:
    """``(state, parent pid, start time)`` of a process from ``/proc``; ``None`` when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return fields[0], int(fields[1]), fields[19]


def _alive(pid: int, start: str | None) -> bool:
    st = _stat(pid)
    return st is not None and st[0] not in "ZX" and (start is None or st[2] == start)


def _descendants(roots: set[int]) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None:
                children.setdefault(st[1], []).append(int(entry))
    out, todo = set(), list(roots)
    while todo:
        for c in children.get(todo.pop(), ()):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def watch(driver: int, interval: float = 0.5) -> None:
    """Watch ``driver`` (run in a separate process, see :func:`start`); when it is gone, SIGKILL
    every process it started (Ray's GCS, raylet, dashboard and runtime-env agents, workers), which Ray
    leaves running when its driver dies without ``ray.shutdown()``.

    Processes are remembered with their start time while the driver lives (orphans lose their parent
    link), so a recycled pid is never killed.
    """
    me, start = os.getpid(), (_stat(driver) or ("X", 0, ""))[2]
    known: dict[int, str] = {}
    while _alive(driver, start):
        for pid in _descendants({driver}) - {me}:
            st = _stat(pid)
            if st is not None:
                known.setdefault(pid, st[2])
        time.sleep(interval)
    for _ in range(20):
        live = {pid for pid, st in known.items() if _alive(pid, st)}
        for pid in _descendants(live) - {me} - set(known):  # started since the last look
            st = _stat(pid)
            if st is not None:
                known[pid] = st[2]
                live.add(pid)
        if not live:
            return
        for pid in live:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        time.sleep(0.1)


def start() -> subprocess.Popen | None:
    """Start :func:`watch` for this process in its own session (so that a signal to this process
    group does not stop it too); ``None`` where there is no ``/proc`` to watch."""
    if not os.path.isdir("/proc"):
        return None
    return subprocess.Popen([sys.executable, os.path.abspath(__file__), str(os.getpid())],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


if __name__ == "__main__":
    watch(int(sys.argv[1]))
