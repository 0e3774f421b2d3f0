"""The typed layer for asyncio: the parts of :mod:`.parts`, awaited.

Each method has the same name and parameters as its sync twin; what does I/O is a
coroutine, and the handles are awaitable (awaiting one is awaiting its result).
Cancelling the task that awaits a motion cancels the motion on the robot; for a
:class:`AsyncReach` (a topic command) it holds the joints where they are.

``motion = await part.move_joint(q)`` returns once the gateway accepted the goal (the
handle, status ACCEPTED or EXECUTING); ``await motion`` (or ``await motion.result()``)
is its result, so ``await (await part.move_joint(q))`` moves and waits. The properties
(``q``, ``pose``, ``state``, ``odom``) never block the event loop: they read what has
arrived (StaleState when nothing has yet, EndpointUnavailable at once for a part the
gateway does not serve); ``connect_async`` subscribes to them as it connects.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Generator, Mapping
from typing import TYPE_CHECKING, Any, Literal

from schemas import MoveRobot_Result

from ..transport.errors import Timeout
from .goals import AsyncGoal, Goal, sent
from .handles import Motion, Reach, Stream
from .navigation import AsyncNavigation
from .parts import Arm, Base, Gripper, Group, Hand, Joints, Torso

if TYPE_CHECKING:
    from .handles import ArrayLike
    from .state import Array


def _goal(m: Motion) -> Goal:
    return m.goal


class AsyncMotion:
    """A motion of /control/move_robot: ``await wait()``, ``await result()``, ``done()``,
    ``await cancel()``; ``async with``: leaving cancels it if it still runs."""

    def __init__(self, motion: Motion) -> None:
        self.sync = motion
        self._goal = AsyncGoal(motion.goal)

    def __repr__(self) -> str:
        return repr(self.sync).replace("<Motion", "<AsyncMotion")

    @property
    def goal_id(self) -> str:
        return self.sync.goal_id

    @property
    def status(self) -> int:
        return self.sync.status

    @property
    def progress(self) -> float:
        return self.sync.progress

    def done(self) -> bool:
        return self.sync.done()

    async def wait(self, timeout: float | None = None) -> bool:
        return await self._goal.wait(timeout)

    async def cancel(self, timeout: float = 5.0) -> None:
        await self._goal.cancel(timeout)

    async def result(self, timeout: float | None = None) -> MoveRobot_Result:
        return self.sync._typed(await self._goal.result(timeout))

    def __await__(self) -> Generator[Any, None, MoveRobot_Result]:
        return self.result().__await__()

    async def __aenter__(self) -> AsyncMotion:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._goal.__aexit__()


class AsyncReach:
    """A topic command followed on its feedback (see :class:`Reach`), awaited."""

    def __init__(self, reach: Reach) -> None:
        self.sync = reach

    @property
    def position(self) -> Array | None:
        return self.sync.position

    @property
    def reached(self) -> bool:
        return self.sync.reached

    def done(self) -> bool:
        return self.sync.done()

    async def wait(self, timeout: float | None = None) -> bool:
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while not self.sync.done():  # a local check of the newest feedback
                if deadline is not None and time.monotonic() >= deadline:
                    return False
                await asyncio.sleep(0.02)
        except asyncio.CancelledError:
            self.sync.cancel()
            raise
        return True

    async def result(self, timeout: float | None = None) -> Array:
        if not await self.wait(timeout):
            raise Timeout("timeout", f"still moving after {timeout:g} s")
        assert self.sync.position is not None
        return self.sync.position

    async def cancel(self) -> None:
        self.sync.cancel()

    def __await__(self) -> Generator[Any, None, Array]:
        return self.result().__await__()

    async def __aenter__(self) -> AsyncReach:
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.sync.cancel()


class AsyncStream:
    """``async with part.stream() as s: await s.send(q)``; leaving ends the stream."""

    def __init__(self, stream: Stream) -> None:
        self.sync = stream

    @property
    def request_id(self) -> int:
        return self.sync.request_id

    async def open(self) -> AsyncStream:
        await asyncio.to_thread(self.sync.open)
        return self

    async def send(self, position: ArrayLike) -> None:
        self.sync.send(position)

    async def close(self) -> None:
        self.sync.close()

    async def __aenter__(self) -> AsyncStream:
        return await self.open()

    async def __aexit__(self, *exc: object) -> None:
        self.sync.close()


class AsyncGroup:
    """A motion group (see :class:`Group`), awaited."""

    def __init__(self, part: Group) -> None:
        self.sync = part
        self.group = part.group
        self.joints = part.joints

    @property
    def q(self) -> Array:
        """The group's joints now (rad), from what has arrived (never waits)."""
        return self.sync.robot._state(0.0).joints(self.group)

    async def move_joint(self, q: ArrayLike, timeout: float = 10.0) -> AsyncMotion:
        """Send the motion; returns its handle once accepted: ``await`` it for the
        result."""
        return AsyncMotion(await sent(lambda: self.sync.move_joint(q, timeout), _goal))

    def stream(self, timeout: float = 10.0) -> AsyncStream:
        return AsyncStream(self.sync.stream(timeout))


class AsyncArm(AsyncGroup):
    sync: Arm

    @property
    def pose(self) -> Array:
        import numpy as np

        st = self.sync.robot._state(0.0)
        if self.group == "Primary":
            return st.left_pose.copy()
        if self.group == "Secondary":
            return st.right_pose.copy()
        return np.concatenate([st.left_pose, st.right_pose])

    async def move_line(self, pose: ArrayLike, timeout: float = 10.0) -> AsyncMotion:
        return AsyncMotion(await sent(lambda: self.sync.move_line(pose, timeout), _goal))

    def stream(
        self, timeout: float = 10.0, kind: Literal["joint", "pose"] = "joint"
    ) -> AsyncStream:
        return AsyncStream(self.sync.stream(timeout, kind))


class AsyncTorso(AsyncGroup):
    sync: Torso

    @property
    def pose(self) -> Array:
        return self.sync.robot._state(0.0).torso_pose.copy()

    async def move_line(self, pose: ArrayLike, timeout: float = 10.0) -> AsyncMotion:
        return AsyncMotion(await sent(lambda: self.sync.move_line(pose, timeout), _goal))


class AsyncJoints:
    """The neck or the waist (see :class:`Joints`), awaited."""

    def __init__(self, part: Joints) -> None:
        self.sync = part
        self.joints = part.joints

    @property
    def q(self) -> Array:
        return self.sync.robot._state(0.0).q[self.sync._idx]

    async def move_joint(self, q: ArrayLike, tol: float = 0.005) -> AsyncReach:
        return AsyncReach(self.sync.move_joint(q, tol))


class AsyncHand:
    def __init__(self, part: Hand) -> None:
        self.sync = part

    @property
    def state(self) -> Any:
        """The newest feedback that has arrived (never waits)."""
        robot = self.sync.robot
        return robot._feeds.latest(self.sync.feedback, robot.max_state_age, 0.0)

    async def set(
        self,
        values: Mapping[str, float] | ArrayLike,
        mode: Literal["position", "velocity", "current"] = "position",
        tol: float = 2.0,
    ) -> AsyncReach:
        return AsyncReach(self.sync.set(values, mode, tol))

    async def close(self, percent: float = 100.0) -> AsyncReach:
        return AsyncReach(self.sync.close(percent))

    async def open(self) -> AsyncReach:
        return AsyncReach(self.sync.open())


class AsyncGripper:
    def __init__(self, part: Gripper) -> None:
        self.sync = part

    @property
    def state(self) -> Any:
        """The newest feedback that has arrived (never waits)."""
        robot = self.sync.robot
        return robot._feeds.latest(self.sync.feedback, robot.max_state_age, 0.0)

    async def set(self, percent: float, tol: float = 2.0) -> AsyncReach:
        return AsyncReach(self.sync.set(percent, tol))

    async def close(self) -> AsyncReach:
        return AsyncReach(self.sync.close())

    async def open(self) -> AsyncReach:
        return AsyncReach(self.sync.open())


class AsyncBase:
    def __init__(self, part: Base) -> None:
        self.sync = part

    async def drive(self, vx: float, wz: float = 0.0, duration: float | None = None) -> None:
        self.sync.drive(vx, wz)
        if duration is None:
            return
        end = time.monotonic() + duration
        try:
            while (left := end - time.monotonic()) > 0:
                await asyncio.sleep(min(0.1, left))
                self.sync.drive(vx, wz)
        finally:
            self.sync.stop()

    async def stop(self) -> None:
        self.sync.stop()

    async def navigate_to(self, x: float, y: float, yaw: float = 0.0) -> AsyncNavigation:
        """:meth:`Base.navigate_to`; the handle is awaitable (its result)."""
        return AsyncNavigation(self.sync.navigate_to(x, y, yaw))

    @property
    def odom(self) -> Any:
        """The newest /feedback/odom that has arrived (never waits)."""
        robot = self.sync.robot
        return robot._feeds.latest("/feedback/odom", robot.max_state_age, 0.0)
