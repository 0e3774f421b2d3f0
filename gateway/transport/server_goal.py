"""A goal as the server holds it (:class:`ServerGoal`): what ``execute`` is given.

It carries the goal, its id, status and result; ``execute`` publishes feedback through
it, waits on cancel requests and ends it (``succeed``, ``abort``, ``canceled``).
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

import msgspec
import zenoh

from schemas import (
    STATUS_ABORTED,
    STATUS_ACCEPTED,
    STATUS_CANCELED,
    STATUS_EXECUTING,
    STATUS_SUCCEEDED,
    TERMINAL,
    Time,
)

from .codec import Format

if TYPE_CHECKING:
    from .action_server import ActionServer


class ServerGoal:
    """An accepted goal on the server: its id, goal, status; feedback and ending."""

    def __init__(self, server: ActionServer, goal_id: str, goal: Any, stamp: Time) -> None:
        self.goal_id = goal_id
        self.goal = goal
        self.stamp = stamp
        self.status = STATUS_ACCEPTED
        self.result: Any = None
        self._server = server
        self._cancel = threading.Event()
        self._done = threading.Event()
        self._waiters: list[tuple[zenoh.Query, Format]] = []
        self._lock = threading.Lock()

    @property
    def cancel_requested(self) -> bool:
        return self._cancel.is_set()

    @property
    def is_active(self) -> bool:
        return self.status not in TERMINAL

    def wait_cancel(self, timeout: float) -> bool:
        """Sleep up to ``timeout`` seconds, waking early if a cancel arrives."""
        return self._cancel.wait(timeout)

    def wait(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)

    def publish_feedback(self, feedback: msgspec.Struct) -> None:
        self._server._feedback(self, feedback)

    def set_executing(self) -> None:
        self._server._set_status(self, STATUS_EXECUTING)

    def succeed(self, result: msgspec.Struct) -> msgspec.Struct:
        self._server._finish(self, STATUS_SUCCEEDED, result)
        return result

    def abort(self, result: msgspec.Struct) -> msgspec.Struct:
        self._server._finish(self, STATUS_ABORTED, result)
        return result

    def canceled(self, result: msgspec.Struct) -> msgspec.Struct:
        self._server._finish(self, STATUS_CANCELED, result)
        return result
