"""The goal queue: request ids, tickets, the queue of motions and the active one.

One counter gives every MoveRobot goal and SetProperty request its id (ruling 6). A goal
takes its :class:`Ticket` when it is accepted, so motions plan and queue in the order
they were accepted, whichever thread gets there first; a StopMove or a fault starts a
new *epoch*, which drops every motion reserved before it, even one still being planned.
"""

from __future__ import annotations

import itertools
import threading
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from .motions import Motion


@dataclass(frozen=True)
class Ticket:
    """A goal's place in line: its request id, its planning turn, the stop epoch."""

    request_id: int
    seq: int
    epoch: int


class Goals:
    """The ids, the queue and the active motion; ``lock`` guards them (held only to swap
    small objects, never while planning or computing)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self._ids = itertools.count(1)
        self.latest_queued = self.latest_finished = self.latest_errordrop = 0
        self.queue: deque[Motion] = deque()
        self.active: Motion | None = None
        self._seq_next = self._seq_done = 0
        self.epoch = 0
        self.epoch_reason = ""
        self._turn = threading.Condition()

    def next_id(self) -> int:
        with self.lock:
            return next(self._ids)

    def reserve(self, motion: bool = True) -> Ticket:
        """Take the next request id when a goal is accepted (a motion also takes the next
        planning turn; a StopMove takes none)."""
        with self.lock:
            seq = self._seq_next if motion else -1
            if motion:
                self._seq_next += 1
            return Ticket(next(self._ids), seq, self.epoch)

    def drop_reserved(self, why: str) -> None:
        """Start a new epoch: every motion reserved before now is dropped for ``why``."""
        with self.lock:
            self.epoch += 1
            self.epoch_reason = why

    @contextmanager
    def turn(self, ticket: Ticket) -> Iterator[None]:
        """Plan and queue in the order the goals were accepted."""
        with self._turn:
            self._turn.wait_for(lambda: self._seq_done == ticket.seq)
        try:
            yield
        finally:
            with self._turn:
                self._seq_done += 1
                self._turn.notify_all()

    def busy_with(self) -> int | None:
        """The request id of the running (or first queued) motion, or None when idle."""
        with self.lock:
            if self.active is not None:
                return self.active.request_id
            return self.queue[0].request_id if self.queue else None

    def busy(self) -> bool:
        with self.lock:
            return self.active is not None or bool(self.queue)

    def pop_next(self) -> Motion | None:
        with self.lock:
            return self.queue.popleft() if self.queue else None

    def take_queue(self) -> list[Motion]:
        """Empty the queue; returns what it held, in order."""
        with self.lock:
            dropped = list(self.queue)
            self.queue.clear()
        return dropped

    def remove_queued(self, motion: Motion) -> bool:
        """Take ``motion`` out of the queue if it is still there."""
        with self.lock:
            if motion in self.queue:
                self.queue.remove(motion)
                return True
            return False
