"""Handles of the typed parts: a :class:`Motion` (a goal of /control/move_robot), a
:class:`Reach` (a topic command followed on its feedback) and a :class:`Stream`.

A Motion has ``wait``, ``done``, ``result``, ``cancel`` and is a context manager that
cancels it on the way out; Ctrl-C while it waits cancels it too. A Reach is done when
the joints are there or have stopped short; ``cancel`` holds them. A Stream opens with
Start*Streaming, sends frames with its request_id and ends with ``streaming_finished``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from schemas import STATUS_CANCELED, STATUS_NAMES, STATUS_SUCCEEDED, MoveRobot_Result

from ..transport.errors import GatewayError, GoalFailed, PayloadError, Timeout
from .goals import Goal
from .subscription import Subscription

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from .robot import Robot
    from .state import Array

    ArrayLike = Sequence[float] | npt.NDArray[np.floating[Any]]

MOVE = "/control/move_robot"
STREAM = "/control/streaming_command"


def floats(values: ArrayLike, n: int, what: str, field: str = "target") -> list[float]:
    """``n`` numbers from a list or array; a PayloadError (the catalog's refusal, a
    ValueError) names ``field`` and the rule otherwise, before anything is sent."""
    import numpy as np

    try:
        out = [float(v) for v in np.asarray(values, dtype=float).ravel()]
    except (TypeError, ValueError):
        raise PayloadError(
            "wrong_type", f"{field}: {what} takes {n} numbers, got {values!r:.60}", field
        ) from None
    if len(out) != n:
        raise PayloadError("bad_length", f"{field}: {what} takes {n} values, got {len(out)}", field)
    return out


class Motion:
    """A motion of /control/move_robot (see the module)."""

    def __init__(self, goal: Goal, what: str) -> None:
        self.goal = goal
        self.what = what

    def __repr__(self) -> str:
        return f"<Motion {self.what} status {STATUS_NAMES.get(self.status, self.status)}>"

    @property
    def goal_id(self) -> str:
        return self.goal.goal_id

    @property
    def status(self) -> int:
        return self.goal.status

    @property
    def progress(self) -> float:
        """The latest feedback's progress, 0 to 1."""
        fb = self.goal.feedback
        return float(fb[-1].progress) if fb else 0.0

    def done(self) -> bool:
        return self.goal.done()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` s for the end; True if it ended. Ctrl-C cancels it."""
        return self.goal.wait(timeout)

    def cancel(self, timeout: float = 5.0) -> None:
        self.goal.cancel(timeout)

    def result(self, timeout: float | None = None) -> MoveRobot_Result:
        """The Result of a motion that succeeded; GoalFailed (``.result`` says why) if it
        ended ABORTED or CANCELED; Timeout, GatewayLost, GoalUnknown as Goal.result."""
        return self._typed(self.goal.result(timeout))

    def _typed(self, raw: Any) -> MoveRobot_Result:
        res: MoveRobot_Result = raw.result
        if raw.status == STATUS_SUCCEEDED and res.success:
            return res
        code = "canceled" if raw.status == STATUS_CANCELED else "aborted"
        # (success = false is a failure whatever the status says; ruling 22)
        raise GoalFailed(
            code,
            f"{self.what} failed: {res.message or STATUS_NAMES.get(raw.status, raw.status)}",
            result=res,
            status=raw.status,
        )

    def __enter__(self) -> Motion:
        return self

    def __exit__(self, *exc: object) -> None:
        self.goal._cancel_quietly()


class Reach:
    """A command sent on a topic and followed on its feedback: done when every joint is
    within ``tol`` of the target, or when they have stopped moving (by less than half
    ``tol`` over ``settle_s`` of the feedback's own stamps) short of it. ``cancel()``
    holds them where they are."""

    def __init__(
        self,
        feed: Subscription,
        read: Callable[[Any], Array],
        target: Array | None,
        tol: float,
        hold: Callable[[Array], None],
        settle_s: float = 0.5,
    ) -> None:
        self._feed, self._read, self.target, self.tol = feed, read, target, tol
        self._hold, self._settle_s = hold, settle_s
        self._ref_t = time.monotonic()
        self._ref: Array | None = None
        self._seen = feed.count
        self.position: Array | None = None
        self._moved = False
        self.reached = False
        self._done = False

    def _update(self) -> None:
        if self._done or self._feed.count == self._seen:
            return
        import numpy as np

        msg = self._feed.latest()
        p = self._read(msg)
        # the robot's clock, where the feedback has one: a simulation slower than real time
        # (a loaded machine) moves its joints slowly in wall time, but not in its own
        header = getattr(msg, "header", None)
        stamp = header.stamp.to_seconds() if header is not None else 0.0
        now = stamp if stamp > 0 else time.monotonic()
        self.position = p
        if self.target is not None and np.all(np.abs(p - self.target) <= self.tol):
            self.reached = self._done = True
        elif self._ref is None or np.max(np.abs(p - self._ref), initial=0.0) > self.tol / 2:
            self._moved = self._ref is not None
            self._ref, self._ref_t = p, now
        elif now - self._ref_t > (self._settle_s if self._moved else 4 * self._settle_s):
            # still: stopped short after moving, or never started (blocked from the start;
            # a longer wait then, as a loaded machine may be slow to begin)
            self._done = True

    def done(self) -> bool:
        self._update()
        return self._done

    def wait(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` s (None: for ever); True once done. Ctrl-C holds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while not self.done():
                left = 0.1 if deadline is None else min(0.1, deadline - time.monotonic())
                if left <= 0:
                    return False
                with contextlib.suppress(Timeout):
                    self._feed.wait(left)
        except KeyboardInterrupt:
            self.cancel()
            raise
        return True

    def result(self, timeout: float | None = None) -> Array:
        """Where the joints ended; Timeout if they are still moving at ``timeout``."""
        if not self.wait(timeout):
            raise Timeout("timeout", f"still moving after {timeout:g} s")
        assert self.position is not None
        return self.position

    def cancel(self) -> None:
        if not self.done() and self.position is not None:
            self._hold(self.position)
            self._done = True

    def __enter__(self) -> Reach:
        return self

    def __exit__(self, *exc: object) -> None:
        self.cancel()


class Stream:
    """An open stream: ``send(position)`` sends one frame with the stream's request_id;
    leaving the ``with`` block (or ``close()``) ends it with ``streaming_finished``.
    Frames must keep coming: the robot holds if none arrives for a watchdog period."""

    def __init__(self, robot: Robot, group: str, start: str, timeout: float) -> None:
        self.robot, self.group, self.start, self.timeout = robot, group, start, timeout
        self.request_id = 0

    def open(self) -> Stream:
        goal = {"type": self.start, "motion_group": self.group}
        res = Motion(self.robot.send_goal(MOVE, goal, timeout=self.timeout), self.start)
        self.request_id = res.result(self.timeout).request_id
        return self

    def send(self, position: ArrayLike) -> None:
        if not self.request_id:
            raise ValueError("the stream is not open: use `with part.stream() as s:`")
        import numpy as np

        xs = [float(v) for v in np.asarray(position, dtype=float).ravel()]
        self.robot.publish(STREAM, {"request_id": self.request_id, "position": xs})

    def close(self) -> None:
        if self.request_id:
            rid, self.request_id = self.request_id, 0
            self.robot.publish(STREAM, {"request_id": rid, "streaming_finished": True})

    def __enter__(self) -> Stream:
        return self.open()

    def __exit__(self, exc_type: object, *exc: object) -> None:
        try:
            self.close()
        except GatewayError:
            if exc_type is None:  # do not hide what ended the block
                raise
