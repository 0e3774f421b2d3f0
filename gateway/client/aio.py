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
from typing import Any, Literal, overload

import schemas as _S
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
from .goals import AsyncGoal, sent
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

    # --- next's typed overloads: `python -m gateway.client.typed` writes them ---
    @overload
    async def next(
        self,
        name: Literal[
            "/camera_l/color/camera_info",
            "/camera_r/color/camera_info",
            "/orbbec/front/camera_info",
            "/orbbec/rear/camera_info",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.CameraInfo: ...
    @overload
    async def next(
        self,
        name: Literal["/camera/kfc_compressed"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.CompressedImage: ...
    @overload
    async def next(
        self,
        name: Literal[
            "/feedback/gripper/left",
            "/feedback/gripper/right",
            "/feedback_sim/gripper/left",
            "/feedback_sim/gripper/right",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.GripperState: ...
    @overload
    async def next(
        self,
        name: Literal[
            "/feedback/hand/left",
            "/feedback/hand/right",
            "/feedback_sim/hand/left",
            "/feedback_sim/hand/right",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.HandState: ...
    @overload
    async def next(
        self,
        name: Literal[
            "/camera/left_eye",
            "/camera/left_eye_resize",
            "/camera/right_eye",
            "/camera/right_eye_resize",
            "/camera_l/color/image_rect_raw",
            "/camera_l/depth/image_rect_raw",
            "/camera_r/color/image_rect_raw",
            "/camera_r/depth/image_rect_raw",
            "/orbbec/front/depth",
            "/orbbec/front/rgb",
            "/orbbec/rear/depth",
            "/orbbec/rear/rgb",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.Image: ...
    @overload
    async def next(
        self,
        name: Literal["/imu/chassis/refined"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.Imu: ...
    @overload
    async def next(
        self,
        name: Literal[
            "/feedback/joint",
            "/feedback/joint_sim",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.JointState: ...
    @overload
    async def next(
        self,
        name: Literal[
            "/laser_scan/front",
            "/laser_scan/rear",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.LaserScan: ...
    @overload
    async def next(
        self,
        name: Literal["/feedback/odom"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.Odometry: ...
    @overload
    async def next(
        self,
        name: Literal["/feedback/omni_chassis_motors"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.OmniChassis: ...
    @overload
    async def next(
        self,
        name: Literal["/feedback/chassis_pose"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.PoseStamped: ...
    @overload
    async def next(
        self,
        name: Literal[
            "/feedback/robot_server_state",
            "/feedback/robot_server_state_sim",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.RobotServerState: ...
    @overload
    async def next(
        self,
        name: Literal["/camera/kfc_calib_data"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.String: ...
    @overload
    async def next(
        self,
        name: Literal["/supervisor/system_status"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.SystemStatus: ...
    @overload
    async def next(
        self,
        name: str,
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> Any: ...
    # --- end of next's typed overloads ---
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

    # --- call's typed overloads: `python -m gateway.client.typed` writes them ---
    @overload
    async def call(
        self,
        name: Literal["/map_manager/remove_map"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.DeleteMap_Response: ...
    @overload
    async def call(
        self,
        name: Literal["/save_charging_pose"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.Empty_Response: ...
    @overload
    async def call(
        self,
        name: Literal["/map_manager/get_current_map_info"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.GetMapInfo_Response: ...
    @overload
    async def call(
        self,
        name: Literal["/map_manager/get_map_list"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.GetMapList_Response: ...
    @overload
    async def call(
        self,
        name: Literal[
            "/map_manager/get_map_folder",
            "/map_manager/get_map_name",
        ],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.GetString_Response: ...
    @overload
    async def call(
        self,
        name: Literal["/map_manager/load_map"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.LoadMap_Response: ...
    @overload
    async def call(
        self,
        name: Literal["/mapping_node/set_map_name"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.SetMapName_Response: ...
    @overload
    async def call(
        self,
        name: Literal["/localization_node/relocalization"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.SetPose_Response: ...
    @overload
    async def call(
        self,
        name: Literal[
            "/control/set_property",
            "/control/set_property_sim",
        ],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.SetProperty_Response: ...
    @overload
    async def call(
        self,
        name: Literal[
            "/localization_node/reset_localization",
            "/localization_node/start_localization",
            "/localization_node/stop_localization",
            "/mapping_node/finish_mapping",
            "/mapping_node/start_mapping",
        ],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.Trigger_Response: ...
    @overload
    async def call(
        self,
        name: str,
        request: Any = None,
        timeout: float = 10.0,
    ) -> Any: ...
    # --- end of call's typed overloads ---
    async def call(self, name: str, request: Any = None, timeout: float = 10.0) -> Any:
        return await asyncio.to_thread(self.sync.call, name, request, timeout)

    async def send_goal(
        self,
        name: str,
        goal: Any,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float = 10.0,
    ) -> AsyncGoal:
        g = await sent(lambda: self.sync.send_goal(name, goal, on_feedback, timeout), lambda g: g)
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
