"""Navigation goals: ``robot.base.navigate_to(x, y, yaw)`` and its handle.

/control/nav2_pose is a topic, so the goal's fate comes back on ``_gateway/navigation``
(a NavigationStatus at 5 Hz while it runs and on every change): the handle sends the
goal with a stamp of its own and follows the statuses whose ``goal_stamp`` is that
stamp. A goal the gateway refuses (not in AUTONOMOUS mode, say) gets no status but an
``_gateway/events`` record on /control/nav2_pose: the handle ends with it.

>>> with connect() as robot:                                   # doctest: +SKIP
...     nav = robot.base.navigate_to(3.8, -0.25, 0.6)
...     status = nav.result(timeout=120)     # GoalFailed if it failed or was canceled
...     print(status.state, status.goal_id)

``cancel()`` publishes a zero /control/cmd_vel, which cancels a running navigation
(ruling 16): the base comes to rest within its acceleration limits.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Generator
from typing import TYPE_CHECKING, Any

from schemas import NAV_TERMINAL, Event, NavigationStatus, Time

from ..transport.errors import GoalFailed, Timeout

if TYPE_CHECKING:
    from .robot import Robot

GOAL = "/control/nav2_pose"
STATUS = "_gateway/navigation"
END_CODES = ("goal_reached", "goal_failed", "goal_canceled")


class Navigation:
    """One /control/nav2_pose goal, followed on ``_gateway/navigation``.

    ``status`` is its newest NavigationStatus (None before the first), ``state`` its
    state (``"sent"`` before the first), ``goal_id`` the gateway's number for it (0
    until known). ``wait``, ``done``, ``result``, ``cancel``; a context manager that
    cancels it on the way out if it still runs.
    """

    def __init__(self, robot: Robot, x: float, y: float, yaw: float) -> None:
        for name, v in (("x", x), ("y", y), ("yaw", yaw)):
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v}")
        self.robot = robot
        self.target = (float(x), float(y), float(yaw))
        self.stamp = Time.now()
        self._status: NavigationStatus | None = None
        self.refusal: Event | None = None
        self._cond = threading.Condition()
        n = robot.node
        self._subs: list[Any] = [
            n.subscribe(STATUS, NavigationStatus, self._on_status),
            n.subscribe("_gateway/events", Event, self._on_event),
        ]
        try:
            robot.publish(
                GOAL,
                {
                    "header": {
                        "frame_id": "map",
                        "stamp": {"sec": self.stamp.sec, "nanosec": self.stamp.nanosec},
                    },
                    "pose": {
                        "position": {"x": self.target[0], "y": self.target[1]},
                        "orientation": {"z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
                    },
                },
            )
        except BaseException:
            self._close()
            raise

    def __repr__(self) -> str:
        x, y, yaw = self.target
        return f"<Navigation to ({x:g}, {y:g}, {yaw:g}) goal {self.goal_id}: {self.state}>"

    def _on_status(self, s: NavigationStatus) -> None:
        if s.goal_stamp != self.stamp:
            return
        with self._cond:
            self._status = s
            self._cond.notify_all()
        if s.state in NAV_TERMINAL:
            self._close()

    def _on_event(self, e: Event) -> None:
        # a refusal of a nav2_pose goal before ours got any status is ours
        if not e.source.endswith(GOAL) or e.code in END_CODES:
            return
        with self._cond:
            if self._status is None and self.refusal is None:
                self.refusal = e
                self._cond.notify_all()

    def _close(self) -> None:
        subs, self._subs = self._subs, []
        for s in subs:
            # the session may be closing: nothing left to undeclare then
            with contextlib.suppress(Exception):
                s.undeclare()

    @property
    def status(self) -> NavigationStatus | None:
        """The newest NavigationStatus of this goal (None before the first)."""
        return self._status

    @property
    def goal_id(self) -> int:
        return self._status.goal_id if self._status is not None else 0

    @property
    def state(self) -> str:
        if self.refusal is not None:
            return "refused"
        return self.status.state if self.status is not None else "sent"

    def done(self) -> bool:
        return self.refusal is not None or (
            self.status is not None and self.status.state in NAV_TERMINAL
        )

    def wait(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` s (None: for ever); True once the goal has ended (or
        was refused). Ctrl-C cancels it."""
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            with self._cond:
                while not self.done():
                    left = None if deadline is None else deadline - time.monotonic()
                    if left is not None and left <= 0:
                        return False
                    self._cond.wait(0.1 if left is None else min(0.1, left))
        except KeyboardInterrupt:
            self.cancel()
            raise
        return True

    def result(self, timeout: float | None = None) -> NavigationStatus:
        """The final status once ``reached``; GoalFailed (code ``aborted`` for failed,
        ``canceled``, ``rejected`` for a refused goal; the message says why) otherwise,
        Timeout if it still runs at ``timeout``."""
        if not self.wait(timeout):
            raise Timeout("timeout", f"navigation still {self.state} after {timeout:g} s")
        if self.refusal is not None:
            e = self.refusal
            raise GoalFailed("rejected", e.message, e.field)
        s = self.status
        assert s is not None
        if s.state == "reached":
            return s
        code = "canceled" if s.state == "canceled" else "aborted"
        raise GoalFailed(code, f"navigation {s.state}: {s.reason}", result=s)

    def cancel(self) -> None:
        """Stop the goal if it still runs: a zero /control/cmd_vel (ruling 16)."""
        if not self.done():
            self.robot.publish("/control/cmd_vel", {})

    def __enter__(self) -> Navigation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.cancel()
        self._close()


class AsyncNavigation:
    """:class:`Navigation` awaited: ``await wait()``, ``await result()``, ``done()``,
    ``await cancel()``; awaiting it awaits its result; cancelling the awaiting task
    cancels the goal."""

    def __init__(self, nav: Navigation) -> None:
        self.sync = nav

    def __repr__(self) -> str:
        return repr(self.sync).replace("<Navigation", "<AsyncNavigation")

    @property
    def goal_id(self) -> int:
        return self.sync.goal_id

    @property
    def state(self) -> str:
        return self.sync.state

    @property
    def status(self) -> NavigationStatus | None:
        return self.sync.status

    def done(self) -> bool:
        return self.sync.done()

    async def wait(self, timeout: float | None = None) -> bool:
        import asyncio

        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while not self.sync.done():
                if deadline is not None and time.monotonic() >= deadline:
                    return False
                await asyncio.sleep(0.02)
        except asyncio.CancelledError:
            self.sync.cancel()
            raise
        return True

    async def result(self, timeout: float | None = None) -> NavigationStatus:
        if not await self.wait(timeout):
            raise Timeout("timeout", f"navigation still {self.state} after {timeout:g} s")
        return self.sync.result(0)

    async def cancel(self) -> None:
        self.sync.cancel()

    def __await__(self) -> Generator[Any, None, NavigationStatus]:
        return self.result().__await__()

    async def __aenter__(self) -> AsyncNavigation:
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.sync.__exit__()
