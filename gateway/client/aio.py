"""The asyncio face of the SDK: :class:`AsyncRobot` and :func:`connect_async`.

Every public method of :class:`Robot` is here with the same name and parameters (a test
holds them together); what does I/O is a coroutine, topics are async iterators, handles
are awaitable. ``async with connect_async(...) as robot:`` connects and closes in one
line; ``robot = await connect_async(...)`` works too.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable, Generator, Sequence
from typing import Any

from schemas import Endpoint, Event, GatewayInfo, GetResultResponse

from ..transport import DEFAULT_ENDPOINT, Format
from .aparts import (
    AsyncArm,
    AsyncBase,
    AsyncGripper,
    AsyncGroup,
    AsyncHand,
    AsyncJoints,
    AsyncTorso,
)
from .connection import ConnectionState
from .goals import AsyncGoal
from .robot import Robot, connect
from .state import RobotState
from .subscription import AsyncSubscription

#: What the async parts' properties read (subscribed by connect_async).
FEEDS = (
    "/feedback/robot_server_state",
    "/feedback/odom",
    "/feedback/hand/left",
    "/feedback/hand/right",
    "/feedback/gripper/left",
    "/feedback/gripper/right",
)


class AsyncRobot:
    """A connection to one gateway, for asyncio (see :func:`connect_async`)."""

    def __init__(self, robot: Robot) -> None:
        self.sync = robot
        self.node = robot.node
        self.connection = robot.connection
        self.max_state_age = robot.max_state_age
        self.stop_on_loss_token = robot.stop_on_loss_token
        self.left_arm = AsyncArm(robot.left_arm)
        self.right_arm = AsyncArm(robot.right_arm)
        self.both_arms = AsyncArm(robot.both_arms)
        self.torso = AsyncTorso(robot.torso)
        self.whole_body = AsyncGroup(robot.whole_body)
        self.neck = AsyncJoints(robot.neck)
        self.waist = AsyncJoints(robot.waist)
        self.left_hand, self.right_hand = AsyncHand(robot.left_hand), AsyncHand(robot.right_hand)
        self.left_gripper = AsyncGripper(robot.left_gripper)
        self.right_gripper = AsyncGripper(robot.right_gripper)
        self.base = AsyncBase(robot.base)

    @property
    def info(self) -> GatewayInfo:
        return self.sync.info

    @property
    def connection_state(self) -> ConnectionState:
        return self.sync.connection_state

    @property
    def state(self) -> RobotState:
        """As :attr:`Robot.state`; never blocks the loop (StaleState until the first
        state arrived: connect_async waits for it where the gateway serves it)."""
        return self.sync._state(0.0)

    async def stop(self, timeout: float = 10.0) -> Any:
        return await asyncio.to_thread(self.sync.stop, timeout)

    async def wait_connected(self, timeout: float = 10.0) -> None:
        await asyncio.to_thread(self.sync.wait_connected, timeout)

    async def __aenter__(self) -> AsyncRobot:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        await asyncio.to_thread(self.sync.close)

    def resolve(self, name: str) -> tuple[str, Endpoint]:
        return self.sync.resolve(name)

    def available(self, name: str) -> bool:
        return self.sync.available(name)

    def subscribe(
        self, name: str, callback: Callable[[Any], None] | None = None, keep: int = 100
    ) -> AsyncSubscription:
        """Messages of a topic (see :class:`AsyncSubscription`): ``async with
        robot.subscribe(name) as s``, or ``s = await robot.subscribe(name)`` (declaring
        a subscriber is local and does not wait); ``callback`` runs on Zenoh's thread."""
        s = AsyncSubscription(keep)

        def on(msg: Any) -> None:
            s._on_thread(msg)
            if callback is not None:
                callback(msg)

        s.sync = self.sync.subscribe(name, on, keep=1)
        return s

    async def next(
        self, name: str, timeout: float = 5.0, where: Callable[[Any], bool] | None = None
    ) -> Any:
        async with self.subscribe(name, keep=10) as s:
            return await s.wait(timeout, where)

    async def stream(self, name: str, keep: int = 100) -> AsyncIterator[Any]:
        """Messages of a topic as they arrive (the oldest are dropped if not consumed)."""
        async with self.subscribe(name, keep=keep) as s:
            async for msg in s:
                yield msg

    def events(self, callback: Callable[[Event], None] | None = None) -> AsyncSubscription:
        """Records of ``_gateway/events``, as :meth:`subscribe` (``async with`` or await)."""
        s = AsyncSubscription()

        def on(msg: Any) -> None:
            s._on_thread(msg)
            if callback is not None:
                callback(msg)

        s.sync = self.sync.events(on)
        return s

    async def publish(self, name: str, msg: Any) -> None:
        self.sync.publish(name, msg)

    async def call(self, name: str, request: Any = None, timeout: float = 10.0) -> Any:
        return await asyncio.to_thread(self.sync.call, name, request, timeout)

    async def send_goal(
        self,
        name: str,
        goal: Any,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float = 10.0,
    ) -> AsyncGoal:
        g = await asyncio.to_thread(self.sync.send_goal, name, goal, on_feedback, timeout)
        return AsyncGoal(g)

    async def action(
        self,
        name: str,
        goal: Any,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float | None = None,
    ) -> GetResultResponse:
        """Send a goal and await its result; cancelling the task cancels the goal."""
        async with await self.send_goal(name, goal, on_feedback) as g:
            return await g.result(timeout)


class _Connecting:
    """What connect_async returns: await it, or use it in ``async with``."""

    def __init__(self, kw: dict[str, Any]) -> None:
        self._kw = kw
        self._robot: AsyncRobot | None = None

    async def _open(self) -> AsyncRobot:
        robot = AsyncRobot(await asyncio.to_thread(lambda: connect(**self._kw)))
        # The parts' properties read what has arrived and never wait on the loop, so
        # what they read is subscribed now, where the gateway serves it.
        for name in FEEDS:
            if robot.available(name):
                robot.sync._feeds.get(name)
        if robot.available("/feedback/robot_server_state"):
            feed = robot.sync._feeds.get("/feedback/robot_server_state")
            with contextlib.suppress(TimeoutError):  # so that robot.state answers at once
                await asyncio.to_thread(feed.wait, 2.0)
        return robot

    def __await__(self) -> Generator[Any, None, AsyncRobot]:
        return self._open().__await__()

    async def __aenter__(self) -> AsyncRobot:
        self._robot = await self._open()
        return self._robot

    async def __aexit__(self, *exc: object) -> None:
        if self._robot is not None:
            await self._robot.close()


def connect_async(
    endpoint: str | Sequence[str] = DEFAULT_ENDPOINT,
    namespace: str = "",
    timeout: float = 10.0,
    encoding: Format = "msgpack",
    config_file: str | None = None,
    reconnect: bool = True,
    wait: float = 0.0,
    max_state_age: float = 0.5,
    stop_on_loss: bool = False,
) -> _Connecting:
    """As :func:`connect`, for asyncio: ``async with connect_async(...) as robot:`` or
    ``robot = await connect_async(...)``."""
    return _Connecting(
        dict(
            endpoint=endpoint,
            namespace=namespace,
            timeout=timeout,
            encoding=encoding,
            config_file=config_file,
            reconnect=reconnect,
            wait=wait,
            max_state_age=max_state_age,
            stop_on_loss=stop_on_loss,
        )
    )
