"""The processes a gateway starts (the estimators, the cameras' renderer), so that a
process that must end at once (``rgw sim`` past its shutdown grace, cli/shutdown.py)
takes them with it instead of leaving them to notice their closed pipe, which a child
still in its imports does only when they are done."""

from __future__ import annotations

import contextlib
import subprocess
import threading
from typing import Any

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
