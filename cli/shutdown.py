"""Stopping ``rgw sim`` and ``rgw serve`` on SIGINT or SIGTERM, at any moment.

The handler is installed before anything starts, so a Ctrl-C while the gateway, the
simulator or a child process is still starting never lands as a ``KeyboardInterrupt``
in the middle of an import or a constructor (which left ``rgw sim`` running with its
threads when it did). It sets :attr:`Shutdown.stop`; the command closes the gateway
as soon as it can. Should that take longer than ``grace`` seconds (a start-up step that
does not look at the event, a close that hangs), the process ends anyway: its children
(the estimators, the cameras' renderer) run in process groups of their own, so a
terminal's Ctrl-C does not kill them midway; each exits when its pipe to the gateway
closes, and one still in its imports is killed (:mod:`gateway.children`) before the
process ends.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from types import FrameType
from typing import Final

#: A clean close with the cameras' renderer took over 3 s on a busy 2-core machine (and
#: was cut short, its shared memory left behind); the issue's bound is 5 s in all, and the
#: last second is for killing the children that did not leave
GRACE_S: Final = 4.0


class Shutdown:
    """SIGINT/SIGTERM set :attr:`stop`; ``grace`` s later the process exits regardless."""

    def __init__(self, name: str, grace: float = GRACE_S) -> None:
        if not grace > 0:
            raise ValueError(f"grace must be > 0 s, got {grace}")
        self.name = name
        self.grace = grace
        self.stop = threading.Event()

    def install(self) -> Shutdown:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        if self.stop.is_set():
            return
        from gateway import children

        self.stop.set()
        children.stopping.set()  # a start-up waiting on a child gives up
        t = threading.Timer(self.grace, self._exit_now, args=(signum,))
        t.daemon = True
        t.start()

    def _exit_now(self, signum: int) -> None:
        print(
            f"{self.name}: not stopped {self.grace:g} s after {signal.Signals(signum).name}; "
            "exiting now",
            file=sys.stderr,
            flush=True,
        )
        from gateway import children

        children.kill_all()  # a child still in its imports would notice only later
        os._exit(128 + signum)
