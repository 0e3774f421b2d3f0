"""The Python client SDK.

>>> from gateway.client import connect                      # doctest: +SKIP
>>> with connect("tcp/127.0.0.1:7447") as robot:
...     print(robot.state.q)                               # 20 joints, numpy, rad
...     robot.torso.move_joint([0.0, 0.2, -0.2]).result(timeout=30)
...     pose = robot.left_arm.pose; pose[2] += 0.05
...     with robot.left_arm.move_line(pose) as motion:      # leaving cancels it
...         motion.wait(timeout=30)
...     robot.left_hand.close().wait(timeout=5)
...     robot.call("/control/set_property", {"property_type": "SpeedRatio", "value": "0.5"})

Two layers. The typed parts (:mod:`.parts`): ``left_arm``, ``right_arm``, ``both_arms``,
``torso``, ``whole_body``, ``neck``, ``waist``, ``left_hand``/``right_hand``,
``left_gripper``/``right_gripper``, ``base`` and ``state``. Under them the generic calls
by catalog name (:mod:`.robot`): ``subscribe``, ``next``, ``stream``, ``publish``,
``call``, ``send_goal``, ``action``. :func:`connect_async` gives the same for asyncio
(:mod:`.aio`). How the client connects, watches the gateway and comes back is
:mod:`.connection`; the exceptions are one tree (:mod:`gateway.transport.errors`), all
importable from here.

Modules: ``robot`` (Robot, connect), ``aio`` (AsyncRobot, connect_async), ``connection``
(the health policy), ``fleet`` (discover, Fleet: the robots on the network),
``subscription``, ``goals`` (goal handles), ``parts``, ``handles`` and ``aparts`` (the
typed layer and its handles), ``state`` (RobotState).
"""

from typing import TYPE_CHECKING, Any

from ..transport.errors import (
    CommandError,
    ContractMismatch,
    EndpointUnavailable,
    GatewayError,
    GatewayLost,
    GatewayNotFound,
    GoalFailed,
    GoalRejected,
    GoalUnknown,
    InputError,
    LinkError,
    PayloadError,
    Refused,
    ServiceError,
    StaleState,
    Timeout,
    UnknownName,
)
from .connection import ConnectionState
from .fleet import Fleet, FleetEvent, FleetRobot, discover
from .goals import AsyncGoal, Goal
from .handles import Motion, Reach, Stream
from .navigation import AsyncNavigation, Navigation
from .robot import Robot, connect
from .state import RobotState
from .subscription import AsyncSubscription, Subscription

if TYPE_CHECKING:
    from .aio import AsyncRobot, connect_async
    from .aparts import AsyncMotion, AsyncReach, AsyncStream

#: The asyncio client's names, imported on first use: asyncio is a sixth of `import
#: gateway.client` (docs/performance.md), and a sync script never needs it
_LAZY = {
    "AsyncRobot": ".aio",
    "connect_async": ".aio",
    "AsyncMotion": ".aparts",
    "AsyncReach": ".aparts",
    "AsyncStream": ".aparts",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "AsyncGoal",
    "AsyncMotion",
    "AsyncNavigation",
    "AsyncReach",
    "AsyncRobot",
    "AsyncStream",
    "AsyncSubscription",
    "CommandError",
    "ConnectionState",
    "ContractMismatch",
    "EndpointUnavailable",
    "Fleet",
    "FleetEvent",
    "FleetRobot",
    "GatewayError",
    "GatewayLost",
    "GatewayNotFound",
    "Goal",
    "GoalFailed",
    "GoalRejected",
    "GoalUnknown",
    "InputError",
    "LinkError",
    "Motion",
    "Navigation",
    "PayloadError",
    "Reach",
    "Refused",
    "Robot",
    "RobotState",
    "ServiceError",
    "StaleState",
    "Stream",
    "Subscription",
    "Timeout",
    "UnknownName",
    "connect",
    "connect_async",
    "discover",
]
