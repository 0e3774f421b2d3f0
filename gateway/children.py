"""The processes a gateway starts (the estimators, the cameras' renderer), so that a
process that must end at once (``rgw sim`` past its shutdown grace, cli/shutdown.py)
takes them with it instead of leaving them to notice their closed pipe, which a child
still in its imports does only when they are done."""

from __future__ import annotations

import contextlib
import subprocess
import threading
import time
from typing import Any

#: Set once the process is stopping (SIGINT/SIGTERM, cli/shutdown.py): a start-up step
#: that waits for a child gives up (:func:`check_stopping`) instead of finishing a start
#: that the close would only undo, which on a loaded 2-core machine took longer than the
#: whole shutdown grace (the estimators' imports, 3-4 s)
stopping = threading.Event()


class Stopped(Exception):
    """The process is stopping: the start-up gave up (what it had started is closed)."""


def check_stopping(what: str) -> None:
    """Raise :class:`Stopped` if the process is stopping; ``what`` names the step."""
    if stopping.is_set():
        raise Stopped(f"stopping: {what} not started")


_lock = threading.Lock()
_procs: list[subprocess.Popen[Any]] = []


def register(proc: subprocess.Popen[Any]) -> None:
    """Note ``proc`` as this process's child (forgotten once it has exited)."""
    with _lock:
        _procs[:] = [p for p in _procs if p.poll() is None]
        _procs.append(proc)


def kill_all() -> int:
    """SIGKILL every registered child still running; returns how many."""
    with _lock:
        alive = [p for p in _procs if p.poll() is None]
    for p in alive:
        with contextlib.suppress(OSError):
            p.kill()
    return len(alive)


def reap(deadline: float) -> int:
    """Wait for every registered child until ``deadline`` (``time.monotonic()``), then
    SIGKILL those still running; returns how many were killed."""
    with _lock:
        procs = list(_procs)
    for p in procs:
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
    return kill_all()
