"""The gateway's own wire types (docs/wire.md): action protocol, errors, events, info."""

from __future__ import annotations

import math
import re
from typing import Any, Final

import msgspec

from ._base import (
    MESSAGES,
    STRUCTS,
    CommandError,
    Lenient,
    Strict,
    check_finite_scalar,
    message,
    quote,
)
from .catalog import Endpoint
from .joints import JOINT_NAMES
from .std import Header, Time

#: Version of the wire contract (WIRE.md); bumped on any incompatible change.
CONTRACT_VERSION: Final = "1.24"

# action_msgs/GoalStatus codes
STATUS_UNKNOWN, STATUS_ACCEPTED, STATUS_EXECUTING, STATUS_CANCELING = 0, 1, 2, 3
STATUS_SUCCEEDED, STATUS_CANCELED, STATUS_ABORTED = 4, 5, 6
TERMINAL: Final = frozenset({STATUS_SUCCEEDED, STATUS_CANCELED, STATUS_ABORTED})
STATUS_NAMES: Final = {
    0: "UNKNOWN",
    1: "ACCEPTED",
    2: "EXECUTING",
    3: "CANCELING",
    4: "SUCCEEDED",
    5: "CANCELED",
    6: "ABORTED",
}
# action_msgs/CancelGoal return codes
CANCEL_NONE, CANCEL_REJECTED, CANCEL_UNKNOWN_GOAL, CANCEL_TERMINATED = 0, 1, 2, 3

GOAL_ID_RE: Final = re.compile(r"[0-9a-f]{32}")


def check_goal_id(field: str, goal_id: str) -> None:
    if not GOAL_ID_RE.fullmatch(goal_id):
        raise CommandError(
            "bad_value",
            f"must be 32 lowercase hex characters (a UUID), got {quote(goal_id)}",
            field,
        )


class SendGoalRequest(Strict):
    """``K/_action/send_goal``: ``goal_id`` optional (the server makes one); ``goal`` is the
    action's goal, decoded with the action's Goal type."""

    goal: msgspec.Raw
    goal_id: str = ""

    def __post_init__(self) -> None:
        if self.goal_id:
            check_goal_id("goal_id", self.goal_id)


class SendGoalResponse(Lenient):
    """``K/_action/send_goal``'s reply. A refusal echoes the ``goal_id`` the client sent
    and carries the ``code`` (and ``field``) of ``reply_err``: ``bad_value``,
    ``unavailable``, ``robot_error``, ... (since contract 1.4)."""

    accepted: bool = False
    goal_id: str = ""
    stamp: Time = msgspec.field(default_factory=Time)
    message: str = ""
    code: str = ""
    field: str = ""


class CancelGoalRequest(Strict):
    """``K/_action/cancel_goal``: ``goal_id`` empty (or an empty payload) cancels all."""

    goal_id: str = ""

    def __post_init__(self) -> None:
        if self.goal_id:
            check_goal_id("goal_id", self.goal_id)


class GoalInfo(Lenient):
    goal_id: str = ""
    stamp: Time = msgspec.field(default_factory=Time)


class CancelGoalResponse(Lenient):
    return_code: int = CANCEL_NONE
    goals_canceling: list[GoalInfo] = msgspec.field(default_factory=list)


class GetResultRequest(Strict):
    goal_id: str

    def __post_init__(self) -> None:
        check_goal_id("goal_id", self.goal_id)


class GetResultResponse(Lenient):
    """Sent once the goal is terminal: ``status`` 4 succeeded, 5 canceled, 6 aborted."""

    status: int = STATUS_UNKNOWN
    result: Any = None


class FeedbackMessage(Lenient):
    goal_id: str = ""
    feedback: Any = None


class GoalStatus(Lenient):
    goal_id: str = ""
    stamp: Time = msgspec.field(default_factory=Time)
    status: int = STATUS_UNKNOWN


class GoalStatusArray(Lenient):
    status_list: list[GoalStatus] = msgspec.field(default_factory=list)


class ErrorReply(Lenient):
    """The payload of a ``reply_err``: a short ``code``, the ``message`` and the ``field``
    (dotted path, empty when the request as a whole is at fault)."""

    code: str = ""
    message: str = ""
    field: str = ""


class Event(Lenient):
    """A record on ``_gateway/events``: what happened to a topic command (or to the
    gateway). ``level`` is info, warning or error; ``source`` the endpoint name."""

    stamp: Time = msgspec.field(default_factory=Time)
    level: str = "error"
    source: str = ""
    code: str = ""
    message: str = ""
    field: str = ""


class EndpointInfo(Lenient):
    name: str = ""
    key: str = ""
    kind: str = ""
    type: str = ""
    plain_name: str = ""
    available: bool = True
    #: a topic's nominal rate, Hz of the gateway's clock (since 1.18); 0: published on
    #: change, or the backend does not say
    rate: float = 0.0


class GatewayInfo(Lenient):
    """``_gateway/info``: who answers, how, and which endpoints it serves."""

    name: str = "robot-gateway"
    version: str = ""
    contract_version: str = CONTRACT_VERSION
    backend: str = ""
    clock: str = "wall"
    names: str = "sim"
    namespace: str = ""
    encoding: str = "application/msgpack"
    endpoints: list[EndpointInfo] = msgspec.field(default_factory=list)
    #: ``rgw sim|serve --read-only``: state, sensors and read-only services answer; every
    #: command, changing service and goal is refused with code ``read_only``.
    read_only: bool = False
    #: where the gateway keeps what survives a restart (start-up mode, maps); "" if none
    state_dir: str = ""
    #: what a relaying backend stands in front of, in words (``--backend ros2``: the
    #: ROS 2 domain and what a real robot has no counterpart of); "" for the simulator
    upstream: str = ""
    #: the ROS 2 domain and namespace the backend is a node of (``--backend ros2``),
    #: -1 for none: ``rgw ros2-bridge`` refuses to bridge such a gateway back onto them
    ros_domain_id: int = -1
    ros_namespace: str = ""
    #: the topics of the gateway's own it publishes (since 1.21): names of
    #: ``schemas.GATEWAY_TOPICS`` (``/map``, ``_gateway/navigation``, ``_sim/ground_truth``)
    topics: list[str] = msgspec.field(default_factory=list)
    #: the tools on the wrists, ``left=hand,right=gripper``; "" where the backend does not
    #: say (``rgw fleet`` shows it as the robot's variant)
    end_effectors: str = ""
    #: where the gateway's session listens (its configured endpoints; empty for a gateway
    #: that only connects out, to a router)
    locators: list[str] = msgspec.field(default_factory=list)
    #: the newest ``/supervisor/system_status`` current mode's name and
    #: ``/feedback/robot_server_state`` status at the time of the reply ("" before the
    #: first): the fleet's one-query overview (``rgw fleet``)
    system_mode: str = ""
    robot_status: str = ""


# --- types of an endpoint ----------------------------------------------------------------


def message_type(endpoint: Endpoint) -> type[msgspec.Struct]:
    """The Struct carried by a topic: the ``command`` variant for a command topic whose
    ROS type is standard, otherwise the registered type."""
    if endpoint.command:
        return STRUCTS[endpoint.command]
    return MESSAGES[endpoint.type]


def type_of(name: str) -> type[msgspec.Struct]:
    """A Struct by ROS type name (``sensor_msgs/msg/JointState``) or Python name
    (``MoveRobot_Goal``)."""
    if name in MESSAGES:
        return MESSAGES[name]
    if name in STRUCTS:
        return STRUCTS[name]
    raise KeyError(name)


# --- sim-only keys (``_sim/...``): not part of the robot's interface ---------------------


class SimMotorDropout_Request(Strict):
    """``_sim/motor_dropout``: motor ``joint`` (a joint name) leaves EtherCAT OP for
    ``seconds`` (0, 60]: motor_status INIT, error code 30, robot status Init, brakes on,
    motions dropped; then it comes back to OP by itself."""

    joint: str
    seconds: float = 1.0

    def __post_init__(self) -> None:
        if self.joint not in JOINT_NAMES:
            raise CommandError(
                "unknown_name",
                f"unknown joint {quote(self.joint)}; joints are {', '.join(JOINT_NAMES)}",
                "joint",
            )
        if not 0.0 < self.seconds <= 60.0:
            raise CommandError(
                "out_of_range", f"must be in (0, 60] s, got {self.seconds}", "seconds"
            )


class SimPlaceObstacle_Request(Strict):
    """``_sim/place_obstacle``: stand obstacle ``name`` on the floor at (``x``, ``y``) m
    in the world (the reference map's ``map`` frame) turned by ``yaw`` rad, at once,
    while the robot drives; ``park`` puts it away below the floor instead (the pose is
    then ignored). The simulator checks the name and that it stands inside the room,
    clear of the robot."""

    name: str
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    park: bool = False

    def __post_init__(self) -> None:
        if len(self.name) > 64:
            raise CommandError(
                "too_long",
                f"an obstacle name has at most 64 characters, got {quote(self.name)}",
                "name",
            )
        for field in ("x", "y", "yaw"):
            check_finite_scalar(field, getattr(self, field))
        if abs(self.yaw) > 2 * math.pi:
            raise CommandError(
                "out_of_range", f"must be in [-2 pi, 2 pi] rad, got {self.yaw}", "yaw"
            )


class SimPlaceBox_Request(Strict):
    """``_sim/place_box``: put the grasp scene's box, with its stand, at (``x``, ``y``) m
    in the world turned by ``yaw`` rad, at rest, at once (what a scripted demonstrator
    varies between episodes). The simulator checks that the scene has the box and that
    the place is within reach of the right hand (docs/lerobot.md)."""

    x: float = 0.35
    y: float = -0.25
    yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "yaw"):
            check_finite_scalar(name, getattr(self, name))


@message("robot_gateway/msg/SimCharging")
class SimCharging(Lenient):
    """``_sim/charging`` (sim only, 10 Hz): whether the robot's charging contacts touch
    the dock's. ``along`` (m) is the robot's pad tip along the dock's outward normal
    from the dock's pad tip (the pads meet at <= 0), ``lateral`` (m) sideways along the
    dock's face, ``vertical`` (m) the height difference, ``angle`` (rad) the robot's
    heading from the dock's normal (the robot backs onto the dock: its contacts are on
    the back of the base); ``charging`` when they meet within the tolerances of
    docs/navigation.md."""

    header: Header = msgspec.field(default_factory=Header)
    charging: bool = False
    along: float = 0.0
    lateral: float = 0.0
    vertical: float = 0.0
    angle: float = 0.0


class SimReply(Lenient):
    """The reply of a ``_sim/...`` key."""

    success: bool = True
    message: str = ""


class SimKey(msgspec.Struct, frozen=True):
    """A ``_sim/...`` key of the simulator (docs/wire.md, "Sim-only keys"): not part of
    the robot's interface, so not in the catalog; ``rgw list --sim`` lists these and
    ``rgw call`` calls the services."""

    name: str
    kind: str  # "srv" or "pub", as in the catalog
    type: str
    since: str  # the contract version that brought it
    summary: str


#: Every ``_sim/...`` key a simulated robot serves.
SIM_KEYS: Final = (
    SimKey(
        "_sim/motor_dropout",
        "srv",
        "SimMotorDropout_Request -> SimReply",
        "1.6",
        "a motor leaves EtherCAT OP for `seconds`, then comes back by itself",
    ),
    SimKey(
        "_sim/place_obstacle",
        "srv",
        "SimPlaceObstacle_Request -> SimReply",
        "1.10",
        "place, move or park an obstacle the map does not have",
    ),
    SimKey(
        "_sim/place_box",
        "srv",
        "SimPlaceBox_Request -> SimReply",
        "1.23",
        "put the grasp scene's box (and its stand) somewhere within reach, at rest",
    ),
    SimKey(
        "_sim/ground_truth",
        "pub",
        "geometry_msgs/msg/PoseStamped",
        "1.7",
        "the base's true pose in the world, 50 Hz",
    ),
    SimKey(
        "_sim/charging",
        "pub",
        "robot_gateway/msg/SimCharging",
        "1.12",
        "whether the charging contacts touch the dock's, 10 Hz",
    ),
)
#: The request type of each ``_sim/...`` service (every reply is :class:`SimReply`).
SIM_REQUESTS: Final[dict[str, type[msgspec.Struct]]] = {
    "_sim/motor_dropout": SimMotorDropout_Request,
    "_sim/place_obstacle": SimPlaceObstacle_Request,
    "_sim/place_box": SimPlaceBox_Request,
}
