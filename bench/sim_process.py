"""``rgw sim`` in a process of its own, and a Zenoh client of it, for the long benches
(``bench/fuzz.py``, ``bench/soak.py``): one way to start, wait for and end it."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import psutil
import zenoh

from tests.conftest import free_port, locator

ROOT = Path(__file__).resolve().parent.parent


def client(port: int) -> zenoh.Session:
    """A client-mode session to the gateway on ``port``, multicast scouting off."""
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([locator(port)]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


@contextmanager
def rgw_sim(
    timeout: float = 120.0, wrap: list[str] | None = None
) -> Iterator[tuple[zenoh.Session, psutil.Process]]:
    """Start ``rgw sim`` on a free loopback port with a temporary state directory (its
    log there too), wait until it answers ``_gateway/info``; yields a client session and
    the gateway's process. At the end the session closes and the gateway is terminated
    (by its pid). ``proc.is_running()`` says whether it lasted. ``wrap``: a script and
    its arguments that run ``rgw`` with the arguments after ``--`` (``bench/memtrace.py``)
    instead of ``-m cli.main``."""
    port = free_port()
    with tempfile.TemporaryDirectory() as state, open(Path(state) / "gateway.log", "w") as log:
        run = [*wrap, "--"] if wrap else ["-m", "cli.main"]
        cmd = [sys.executable, *run, "sim", "--listen", locator(port)]
        gw = subprocess.Popen(
            [*cmd, "--state-dir", state],
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + timeout
        s: zenoh.Session | None = None
        try:
            while s is None:
                if gw.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"rgw sim did not start (see {log.name})")
                try:
                    c = client(port)
                    if any(r.ok is not None for r in c.get("_gateway/info", timeout=1.0)):
                        s = c
                    else:
                        c.close()
                except zenoh.ZError:
                    pass
                time.sleep(0.2)
            yield s, psutil.Process(gw.pid)
        finally:
            if s is not None:
                s.close()
            gw.terminate()
            gw.wait(timeout=20)
