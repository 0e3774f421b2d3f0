"""The estimators in a process of their own, so the filter and SLAM never hold the GIL
of the gateway's process (whose 1 kHz control loop is Python).

:class:`EngineProcess` starts a child (``python -m backends.navstack.worker``, a fresh
interpreter: no Zenoh session, threads or ``__main__`` of the parent are inherited) that
runs an :class:`~.engine.Engine`, connected by a socket pair. The parent sends odometry,
gyro rates and scans over it without waiting; the child drains what has arrived, applies
every odometry and gyro sample in order, and runs the filter or SLAM only on the newest
scan of each lidar, so a busy machine drops stale scans instead of falling behind. It
sends back each estimate, and during mapping the map being built (at most once a second,
when it changed). Commands (``call``) are answered in order; the parent waits for each.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from gateway import children

log = logging.getLogger("robot_gateway.navstack")

MAP_PERIOD_S = 1.0


class EngineError(Exception):
    """The estimators refused a command or are gone; the message says why."""


def load_map(folder: str, name: str) -> Any:
    """The map ``name`` of ``folder``, read and checked here, in the estimators' process:
    parsing a hostile file costs this process's time, never the control loop's."""
    from .map_store import MapError, MapStore

    try:
        return MapStore(Path(folder), tidy=False).load(name)
    except MapError as e:
        raise EngineError(str(e)) from e


def _child(inbox: Connection, outbox: Connection) -> None:
    from .engine import Engine
    from .nav_engine import NavEngine
    from .scan import Scan

    eng = Engine()
    nav = NavEngine(lambda *m: outbox.send(m))  # navigation beside the estimators (nav_engine.py)
    last_map = (-1, 0.0)
    health = "ok"  # the last said (localization_health.py)
    outbox.send(("ready",))
    while True:
        try:
            batch = [inbox.recv()]
            while inbox.poll() and len(batch) < 500:
                batch.append(inbox.recv())
        except (EOFError, OSError):
            return
        newest = {m[1]: i for i, m in enumerate(batch) if m[0] == "scan"}
        for i, m in enumerate(batch):
            kind = m[0]
            if kind == "odom":
                eng.on_odom(m[1], (m[2], m[3], m[4]))
                nav.on_odom(m[1])
            elif kind == "gyro":
                eng.on_gyro(m[1], m[2])
            elif kind == "scan" and newest[m[1]] == i:
                _, frame, t, ranges, amin, inc, rmin, rmax = m
                scan = Scan.from_ranges(t, frame, ranges, amin, inc, rmin, rmax)
                est = eng.on_scan(scan)
                nav.on_scan(eng, scan)
                if est is not None:
                    outbox.send(
                        ("estimate", est.stamp, est.pose, est.covariance.tolist(), est.map_odom)
                    )
                now = time.monotonic()
                if (
                    eng.state == "mapping"
                    and eng.map_version != last_map[0]
                    and now - last_map[1] >= MAP_PERIOD_S
                ):
                    grid = eng.current_map()
                    if grid is not None:
                        outbox.send(("map", grid))
                        last_map = (eng.map_version, now)
            elif kind == "call":
                _, cid, method, args = m
                try:
                    if method == "load_map":
                        result = load_map(*args)
                    elif method.startswith("nav_"):
                        result = getattr(nav, method)(eng, *args)
                    else:
                        result = getattr(eng, method)(*args)
                    outbox.send(("reply", cid, True, result))
                except EngineError as e:
                    outbox.send(("reply", cid, False, str(e)))
                except Exception as e:
                    outbox.send(("reply", cid, False, f"{type(e).__name__}: {e}"))
            elif kind == "quit":
                return
        now_health = eng.health.state if eng.state == "localizing" else "ok"
        if now_health != health:
            health = now_health
            outbox.send(("health", health, eng.health.reason()))
        nav.tick(eng)


class EngineProcess:
    """The parent's side. ``on_estimate(t, pose, cov, map_odom)``, ``on_map(grid)`` and
    ``on_nav(message)`` (the navigation's ``nav_*`` messages, :mod:`.nav_engine`) run on
    the receiving thread."""

    def __init__(
        self,
        on_estimate: Callable[[float, Any, Any, Any], None],
        on_map: Callable[[Any], None],
        start_timeout: float = 60.0,
        on_nav: Callable[[tuple[Any, ...]], None] | None = None,
    ) -> None:
        mine, theirs = socket.socketpair()
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "backends.navstack.worker", str(theirs.fileno())],
            pass_fds=[theirs.fileno()],
            env=env,
            stdin=subprocess.DEVNULL,
            # its own process group: a terminal's Ctrl-C reaches the gateway, which
            # closes this process in order, and not this one in the middle of its
            # imports; it exits by itself when the socket closes (the gateway died)
            process_group=0,
        )
        children.register(self._proc)
        theirs.close()
        self._sock = mine
        conn = Connection(os.dup(mine.fileno()))
        self._to_child = self._from_child = conn
        self._send_lock = threading.Lock()
        self._replies: dict[int, tuple[threading.Event, list[Any]]] = {}
        self._ids = itertools.count(1)
        self._on_estimate = on_estimate
        self._on_map = on_map
        self.on_nav = on_nav
        #: ``on_health(state, reason)``: localization's health changed (ok, behind, lost)
        self.on_health: Callable[[str, str], None] | None = None
        self._ready = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._receive, name="navstack-recv", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + start_timeout
        while not self._ready.wait(0.05):
            if children.stopping.is_set():  # SIGTERM while its imports run
                self.close()
                children.check_stopping("the estimators' process")
            rc = self._proc.poll()
            if rc is not None:  # died while starting: said at once, not after the timeout
                self.close()
                raise EngineError(f"the estimators' process exited with code {rc} while starting")
            if time.monotonic() > deadline:
                self.close()
                raise EngineError(f"the estimators' process did not start in {start_timeout} s")

    @property
    def pid(self) -> int:
        return self._proc.pid

    def _receive(self) -> None:
        while True:
            try:
                m = self._from_child.recv()
            except (EOFError, OSError):
                break
            kind = m[0]
            try:
                if kind == "ready":
                    self._ready.set()
                elif kind == "estimate":
                    self._on_estimate(m[1], m[2], np.asarray(m[3]), m[4])
                elif kind == "map":
                    self._on_map(m[1])
                elif kind == "health":
                    if self.on_health is not None:
                        self.on_health(m[1], m[2])
                elif kind.startswith("nav_"):
                    if self.on_nav is not None:
                        self.on_nav(m)
                elif kind == "reply":
                    ev, box = self._replies.pop(m[1], (None, None))
                    if ev is not None and box is not None:
                        box.extend(m[2:])
                        ev.set()
            except Exception:
                log.exception("handling %s from the estimators failed", kind)
        for ev, _ in list(self._replies.values()):
            ev.set()  # whoever waits learns the process is gone

    def send(self, *msg: Any) -> None:
        """Fire and forget (inputs)."""
        if self._closed:
            return
        with self._send_lock:
            try:
                self._to_child.send(msg)
            except (BrokenPipeError, OSError):
                self._closed = True

    def call(self, method: str, *args: Any, timeout: float = 30.0) -> Any:
        cid = next(self._ids)
        ev: threading.Event = threading.Event()
        box: list[Any] = []
        self._replies[cid] = (ev, box)
        self.send("call", cid, method, args)
        if not ev.wait(timeout) or not box:
            self._replies.pop(cid, None)
            raise EngineError(f"the estimators did not answer {method} in {timeout} s")
        ok, result = box
        if not ok:
            raise EngineError(str(result))
        return result

    def close(self) -> None:
        if self._closed and self._proc.poll() is not None:
            return
        if not self._ready.is_set():  # still in its imports: nothing to finish
            self._proc.kill()
        self.send("quit")
        self._closed = True
        try:
            self._proc.wait(timeout=3)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=3)
        with contextlib.suppress(OSError):
            self._sock.shutdown(socket.SHUT_RDWR)
        self._thread.join(timeout=3)
        with contextlib.suppress(OSError):
            self._to_child.close()
        self._sock.close()


if __name__ == "__main__":
    _c = Connection(int(sys.argv[1]))
    _child(_c, _c)
