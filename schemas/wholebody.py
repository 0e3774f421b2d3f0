"""Section 2 of the document: properties, whole-body motion, server state, streaming."""

from __future__ import annotations

import math
from typing import Final, Literal, get_args

import msgspec

from ._base import (
    PI,
    CommandError,
    Lenient,
    Strict,
    UInt64,
    action,
    check_enum,
    check_finite,
    check_length,
    check_unit_quaternion,
    message,
    quote,
    service,
)
from .joints import MOTION_GROUPS

# --- SetProperty -------------------------------------------------------------------


#: SwitchRunMode values.
RUN_MODES: Final = {0: "position", 1: "joint impedance", 2: "drag", 3: "Cartesian impedance"}

PropertyValue = float | bool | int | tuple[float, ...] | None
PropertyType = Literal[
    "SpeedRatio", "TcpPrimary", "TcpSecondary", "ClearError", "SafeLevel", "EnableDrag",
    "EnableSleep", "SwitchRunMode", "JointStiffness", "JointDamping", "CartStiffness",
    "CartDampingRatio",
]  # fmt: skip
MoveType = Literal[
    "MoveJoint", "MoveLine", "StartJointStreaming", "StartEEPoseStreaming", "StopMove"
]
MotionGroup = Literal["Primary", "Secondary", "BothArms", "Torso", "WholeBody"]
#: A goal's group: empty only for StopMove, the whole robot (ruling 24)
GoalGroup = Literal["Primary", "Secondary", "BothArms", "Torso", "WholeBody", ""]
PROPERTY_TYPES: Final = get_args(PropertyType)


def _floats(value: str) -> list[float]:
    parts = [p.strip() for p in value.split(",")]
    out = []
    for i, p in enumerate(parts):
        try:
            out.append(float(p))
        except ValueError:
            raise CommandError(
                "wrong_type", f"item {i} ({quote(p)}) is not a number", "value"
            ) from None
    return out


def _one_float(value: str, what: str) -> float:
    xs = _floats(value)
    if len(xs) != 1:
        raise CommandError("bad_length", f"{what} takes one number, got {len(xs)}", "value")
    if not math.isfinite(xs[0]):
        raise CommandError("not_finite", f"must be a finite number, got {xs[0]}", "value")
    return xs[0]


def _in_range(x: float, lo: float, hi: float, what: str) -> float:
    if not lo <= x <= hi:
        raise CommandError(
            "out_of_range", f"{what} {x:g} is out of range [{lo:g}, {hi:g}]", "value"
        )
    return x


def _flag(value: str, what: str) -> bool:
    v = value.strip()
    if v not in ("0", "1"):
        raise CommandError("bad_enum", f'{what} takes "1" or "0", got {quote(value)}', "value")
    return v == "1"


def _gains(value: str, what: str, unit: str) -> tuple[float, ...]:
    xs = _floats(value)
    if len(xs) not in (1, 14):
        raise CommandError(
            "bad_length",
            f"{what} takes one value or 14 (both arms, left then right), got {len(xs)}",
            "value",
        )
    for i, x in enumerate(xs):
        if not math.isfinite(x) or x < 0:
            raise CommandError(
                "out_of_range", f"{what} item {i} must be finite and >= 0 {unit}, got {x}", "value"
            )
    return tuple(xs)


def parse_property(property_type: str, value: str) -> PropertyValue:
    """Parse and check a SetProperty ``value`` for its ``property_type``.

    Returns a float (SpeedRatio, SafeLevel, CartStiffness, CartDampingRatio), a bool
    (EnableDrag, EnableSleep), an int (SwitchRunMode 0-3), a tuple (Tcp*: x, y, z, qw,
    qx, qy, qz with the quaternion normalised; JointStiffness / JointDamping: 1 or 14
    values) or None (ClearError). Raises CommandError naming ``value`` and the rule.
    """
    check_enum("property_type", property_type, PROPERTY_TYPES)
    if property_type == "SpeedRatio":
        return _in_range(_one_float(value, "SpeedRatio"), 0.01, 1.0, "SpeedRatio")
    if property_type == "SafeLevel":
        return _in_range(_one_float(value, "SafeLevel"), 0.1, 1.0, "SafeLevel")
    if property_type in ("TcpPrimary", "TcpSecondary"):
        xs = _floats(value)
        if len(xs) != 7:
            raise CommandError(
                "bad_length",
                f'{property_type} takes "x, y, z, qw, qx, qy, qz" (7 numbers), got {len(xs)}',
                "value",
            )
        check_finite("value", xs)
        check_unit_quaternion("value", xs[3:])
        n = math.sqrt(sum(c * c for c in xs[3:]))
        return (*xs[:3], *(c / n for c in xs[3:]))
    if property_type == "ClearError":
        if value.strip():
            raise CommandError(
                "bad_value", f"ClearError takes an empty string, got {quote(value)}", "value"
            )
        return None
    if property_type in ("EnableDrag", "EnableSleep"):
        return _flag(value, property_type)
    if property_type == "SwitchRunMode":
        x = _one_float(value, "SwitchRunMode")
        if x not in (0.0, 1.0, 2.0, 3.0):
            raise CommandError(
                "bad_enum",
                "SwitchRunMode takes 0 (position), 1 (joint impedance), 2 (drag) or "
                f"3 (Cartesian impedance), got {quote(value)}",
                "value",
            )
        return int(x)
    if property_type == "JointStiffness":
        return _gains(value, "JointStiffness", "Nm/rad")
    if property_type == "JointDamping":
        return _gains(value, "JointDamping", "Nm*s/rad")
    if property_type == "CartStiffness":
        x = _one_float(value, "CartStiffness")
        if x < 0:
            raise CommandError("out_of_range", f"CartStiffness must be >= 0, got {x:g}", "value")
        return x
    # CartDampingRatio
    x = _one_float(value, "CartDampingRatio")
    if x < 0:
        raise CommandError("out_of_range", f"CartDampingRatio must be >= 0, got {x:g}", "value")
    return x


class SetProperty_Request(Strict):
    """Set one run-time property. ``value`` is always a string; see ``parse_property``."""

    property_type: PropertyType
    value: str = ""

    def __post_init__(self) -> None:
        parse_property(self.property_type, self.value)

    def parsed(self) -> PropertyValue:
        return parse_property(self.property_type, self.value)


class SetProperty_Response(Lenient):
    """``request_id`` from the server's one counter (ruling 6); ``success`` and ``message``
    are added by the server (ruling 10)."""

    request_id: int = 0
    success: bool = False
    message: str = ""


SetProperty = service("robot_interfaces/srv/SetProperty", SetProperty_Request, SetProperty_Response)

# --- MoveRobot -----------------------------------------------------------------------

MOVE_TYPES: Final = get_args(MoveType)
GROUP_NAMES: Final = tuple(MOTION_GROUPS)
#: Groups each MoveLine / StartEEPoseStreaming target may address, with its length.
LINE_LENGTHS: Final = {"Primary": 7, "Secondary": 7, "BothArms": 14, "Torso": 3}
EE_STREAM_LENGTHS: Final = {"Primary": 7, "Secondary": 7, "BothArms": 14}


def check_arm_poses(field: str, values: list[float]) -> None:
    """Each 7 values are [x, y, z, qw, qx, qy, qz]: finite, unit quaternion."""
    check_finite(field, values)
    for k in range(0, len(values), 7):
        check_unit_quaternion(f"{field}[{k + 3}:{k + 7}]", values[k + 3 : k + 7])


def check_joint_target(field: str, values: list[float]) -> None:
    check_finite(field, values)
    for i, v in enumerate(values):
        if not -PI <= v <= PI:
            raise CommandError(
                "out_of_range", f"{v} rad is out of range [-pi, pi] rad", f"{field}[{i}]"
            )


class MoveRobot_Goal(Strict):
    """A whole-body motion. ``target`` depends on ``type`` and ``motion_group``:

    * MoveJoint: joint angles (rad) in [-pi, pi], one per joint of the group (Primary 7,
      Secondary 7, BothArms 14, Torso 3, WholeBody 20).
    * MoveLine: [x, y, z, qw, qx, qy, qz] (m, unit quaternion) for Primary or Secondary,
      14 values (left pose then right) for BothArms, torso [x, z, ry] (m, m, rad) for Torso.
    * StartJointStreaming (any group) / StartEEPoseStreaming (Primary, Secondary,
      BothArms): empty, the stream carries the targets.
    * StopMove: empty; stops the whole robot: the current motion and the queue. Its
      ``motion_group`` may be empty or left out (ruling 24); a group changes nothing.
    """

    type: MoveType
    motion_group: GoalGroup = ""
    target: list[float] = msgspec.field(default_factory=list)

    def __post_init__(self) -> None:
        check_enum("type", self.type, MOVE_TYPES)
        t, g = self.type, self.motion_group
        if g == "" and t != "StopMove":  # ROS's default goal leaves it empty (ruling 24)
            options = ", ".join(repr(a) for a in GROUP_NAMES)
            raise CommandError(
                "missing_field", f"is required for {t}: one of {options}", "motion_group"
            )
        if g != "":
            check_enum("motion_group", g, GROUP_NAMES)
        if t == "MoveJoint":
            n = len(MOTION_GROUPS[g])
            check_length("target", self.target, (n,), f"MoveJoint on {g}")
            check_joint_target("target", self.target)
        elif t == "MoveLine":
            if g not in LINE_LENGTHS:
                raise CommandError(
                    "bad_enum",
                    f"MoveLine takes Primary, Secondary, BothArms or Torso, got {quote(g)}",
                    "motion_group",
                )
            check_length("target", self.target, (LINE_LENGTHS[g],), f"MoveLine on {g}")
            if g == "Torso":
                check_finite("target", self.target)
            else:
                check_arm_poses("target", self.target)
        else:
            if t == "StartEEPoseStreaming" and g not in EE_STREAM_LENGTHS:
                raise CommandError(
                    "bad_enum",
                    f"StartEEPoseStreaming takes Primary, Secondary or BothArms, got {quote(g)}",
                    "motion_group",
                )
            if self.target:
                raise CommandError("bad_length", f"must be empty for {t}", "target")


class MoveRobot_Result(Lenient):
    """``success`` when the motion completed (or, for a Start*Streaming goal, when the stream
    is open); ``request_id`` is the id streaming commands must quote; ``message`` says why
    a motion failed."""

    success: bool = False
    request_id: int = 0
    message: str = ""


class MoveRobot_Feedback(Lenient):
    """Progress of the running motion, 0 to 1, and its state (queued, running, streaming)."""

    request_id: int = 0
    progress: float = 0.0
    state: str = ""


MoveRobot = action(
    "robot_interfaces/action/MoveRobot", MoveRobot_Goal, MoveRobot_Result, MoveRobot_Feedback
)

# --- RobotServerState ----------------------------------------------------------------

SERVER_STATUS: Final = ("Running", "Init", "Error", "Idle")
RUN_MODE_NAMES: Final = ("Position", "Drag", "Impedance", "Sleep")
#: motor_error_code values.
MOTOR_ERRORS: Final = {
    0: "none",
    10: "velocity error over limit",
    20: "position error over limit",
    30: "master offline",
}


@message("robot_interfaces/msg/RobotServerState")
class RobotServerState(Lenient):
    """The controller's state. Arrays of 20 follow the joint order; ``force_sensor`` is
    the left wrench then the right (N, Nm); ``ee_pose`` is left then right [x, y, z, qw,
    qx, qy, qz]; ``torso_pose_X_Z_RY`` is [m, m, rad]; ``timestamp`` is in nanoseconds of
    the backend clock."""

    timestamp: int = 0
    status: str = "Init"
    run_mode: str = "Position"
    latest_queued_id: int = 0
    latest_finished_id: int = 0
    latest_errordrop_id: int = 0
    motor_status: list[str] = msgspec.field(default_factory=list)
    motor_temperature: list[float] = msgspec.field(default_factory=list)
    motor_error_code: list[int] = msgspec.field(default_factory=list)
    joint_position: list[float] = msgspec.field(default_factory=list)
    joint_velocity: list[float] = msgspec.field(default_factory=list)
    joint_torque: list[float] = msgspec.field(default_factory=list)
    force_sensor: list[float] = msgspec.field(default_factory=list)
    ee_pose: list[float] = msgspec.field(default_factory=list)
    torso_pose_X_Z_RY: list[float] = msgspec.field(default_factory=list)


# --- StreamingCommand ----------------------------------------------------------------

STREAM_LENGTHS: Final = (3, 7, 14, 20)


@message("robot_interfaces/msg/StreamingCommand")
class StreamingCommand(Strict):
    """One frame of an open stream. ``request_id`` is the result of the Start*Streaming
    goal; ``position`` holds joint angles (the group's count) or arm poses (7 or 14);
    ``streaming_finished`` ends the stream with this frame. Whether the length fits the
    open stream is checked by the controller, which knows the stream."""

    request_id: UInt64 = 0
    streaming_finished: bool = False
    position: list[float] = msgspec.field(default_factory=list)

    def __post_init__(self) -> None:
        if self.request_id < 1:
            raise CommandError(
                "out_of_range", "must be the id returned by Start*Streaming (>= 1)", "request_id"
            )
        if not (self.streaming_finished and not self.position):
            check_length("position", self.position, STREAM_LENGTHS, "a streaming frame")
        check_finite("position", self.position)
