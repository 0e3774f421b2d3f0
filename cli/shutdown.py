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
import time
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
        self._signalled_at = 0.0  # time.monotonic() of the first signal

    def install(self) -> Shutdown:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        if self.stop.is_set():
            return
        from gateway import children

        self._signalled_at = time.monotonic()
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

    def finish(self) -> None:
        """Bound what is left of the exit, once the gateway is closed after a signal.

        Each child gets until the grace to exit and is killed then. The interpreter's
        own exit comes next (non-daemon Zenoh callback threads joined, modules and native
        objects destroyed): 90 % of the whole exit at load 11 (0.4-1.2 s after a close of
        0.05-0.12 s), and past 5 s at load 20-25, with exit code 0, because the grace
        timer is a daemon thread, which no longer runs once the interpreter finalizes. So
        the kernel bounds it: SIGALRM, whose default action ends the process, at the
        grace (the process then ends by that signal). The children are killed half a
        second before; the handler itself may run a second late on a starved machine,
        hence no later than the grace."""
        from gateway import children

        deadline = self._signalled_at + self.grace
        children.reap(deadline - 0.5)
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.setitimer(signal.ITIMER_REAL, max(0.05, deadline - time.monotonic()))
