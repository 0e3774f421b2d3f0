"""Section 4 of the document, motion parts: velocity, swerve modules, odometry, poses."""

from __future__ import annotations

import math
from typing import Final

import msgspec

from ._base import (
    CommandError,
    Strict,
    check_finite_scalar,
    check_length,
    check_range,
    check_scalar_range,
    message,
    quote,
    struct,
)
from .geometry import Pose, PoseStamped, PoseWithCovariance, Twist, TwistWithCovariance, check_pose
from .std import Header

LINEAR_RANGE: Final = (-1.0, 1.0)  # m/s
ANGULAR_RANGE: Final = (-1.0, 1.0)  # rad/s
STEER_RANGE: Final = (-math.pi / 2, math.pi / 2)  # rad
WHEEL_SPEED_RANGE: Final = (-1.0, 1.0)  # m/s
MODULES: Final = ("LF", "RF", "LB", "RB")


@struct
class VelocityCommand(Twist):
    """``/control/cmd_vel``: a geometry_msgs/Twist with ``linear.x`` in [-1, 1] m/s and
    ``angular.z`` in [-1, 1] rad/s; the other four components must be 0."""

    def __post_init__(self) -> None:
        check_scalar_range("linear.x", self.linear.x, *LINEAR_RANGE, "m/s")
        check_scalar_range("angular.z", self.angular.z, *ANGULAR_RANGE, "rad/s")
        for f, v in (
            ("linear.y", self.linear.y),
            ("linear.z", self.linear.z),
            ("angular.x", self.angular.x),
            ("angular.y", self.angular.y),
        ):
            check_finite_scalar(f, v)
            if v != 0.0:
                raise CommandError(
                    "not_allowed", "must be 0: the base takes linear.x and angular.z only", f
                )


@message("robot_interfaces/msg/OmniChassis")
class OmniChassis(Strict):
    """Swerve modules in the order LF, RF, LB, RB: ``position`` steering angle in
    [-pi/2, pi/2] rad, ``speed`` wheel speed in [-1, 1] m/s. Used by the feedback
    ``/feedback/omni_chassis_motors`` and, checked, by the command ``/control/omni_chassis``."""

    header: Header = msgspec.field(default_factory=Header)
    position: list[float] = msgspec.field(default_factory=list)
    speed: list[float] = msgspec.field(default_factory=list)


@struct
class OmniChassisCommand(OmniChassis):
    """``/control/omni_chassis``: 4 steering angles and 4 wheel speeds, in range."""

    def __post_init__(self) -> None:
        check_length("position", self.position, (4,), "LF, RF, LB, RB steering")
        check_length("speed", self.speed, (4,), "LF, RF, LB, RB speed")
        check_range("position", self.position, *STEER_RANGE, "rad")
        check_range("speed", self.speed, *WHEEL_SPEED_RANGE, "m/s")


@message("nav_msgs/msg/Odometry")
class Odometry(Strict):
    """Wheel odometry: ``header.frame_id`` "odom", ``child_frame_id`` "base_footprint";
    twist in the child frame (linear.x in [-1, 1] m/s, angular.z in [-1, 1] rad/s)."""

    header: Header = msgspec.field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = msgspec.field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = msgspec.field(default_factory=TwistWithCovariance)


def check_planar_pose(field: str, pose: Pose) -> None:
    """A base pose: finite, unit quaternion, on the floor (z = 0) and upright (a rotation
    about z only: qx = qy = 0 within the quaternion tolerance)."""
    check_pose(field, pose)
    if pose.position.z != 0.0:
        raise CommandError(
            "not_allowed", "must be 0: the base moves on the floor", f"{field}.position.z"
        )
    q = pose.orientation
    if abs(q.x) > 1e-3 or abs(q.y) > 1e-3:
        raise CommandError(
            "not_allowed", "must be a rotation about z only (x = y = 0)", f"{field}.orientation"
        )


@struct
class NavGoal(PoseStamped):
    """``/control/nav2_pose``: a goal in the ``map`` frame (``header.frame_id`` "map" or
    empty), planar, with a unit quaternion."""

    def __post_init__(self) -> None:
        if self.header.frame_id not in ("", "map"):
            raise CommandError(
                "bad_value",
                f'goals are in the map frame ("map" or ""), got {quote(self.header.frame_id)}',
                "header.frame_id",
            )
        check_planar_pose("pose", self.pose)


@struct
class RelativeGoal(PoseStamped):
    """``/control/ctrl_pose``: a planar pose relative to the current base pose, in the
    frame ``base_footprint`` (``header.frame_id`` "base_footprint" or empty), with a
    unit quaternion: turn in place, straight line, turn in place; it stops if an
    obstacle comes within 0.25 m in the direction of motion (ruling 17)."""

    def __post_init__(self) -> None:
        if self.header.frame_id not in ("", "base_footprint"):
            raise CommandError(
                "bad_value",
                'a relative goal is in the base\'s frame ("base_footprint" or ""), got '
                f"{quote(self.header.frame_id)}",
                "header.frame_id",
            )
        check_planar_pose("pose", self.pose)


def check_covariance(field: str, cov: list[float]) -> None:
    """A 6x6 row-major covariance: finite, symmetric and positive semi-definite (checked
    by a Cholesky factorisation of ``C + eps I``, eps relative to C's scale)."""
    check_length(field, cov, (36,), "a 6x6 covariance")
    check_range(field, cov, -1e9, 1e9)
    scale = max(max(abs(v) for v in cov), 1e-12)
    for i in range(6):
        for j in range(i + 1, 6):
            a, b = cov[6 * i + j], cov[6 * j + i]
            if abs(a - b) > 1e-9 * scale:
                raise CommandError(
                    "not_symmetric",
                    f"must be symmetric: [{i}][{j}] = {a} but [{j}][{i}] = {b}",
                    f"{field}[{6 * i + j}]",
                )
    eps = 1e-9 * scale
    L = [[0.0] * 6 for _ in range(6)]
    for i in range(6):
        for j in range(i + 1):
            s = cov[6 * i + j] + (eps if i == j else 0.0) - sum(L[i][k] * L[j][k] for k in range(j))
            if i == j:
                if s <= 0.0:
                    raise CommandError(
                        "not_psd",
                        "must be positive semi-definite (it has a negative eigenvalue)",
                        field,
                    )
                L[i][i] = math.sqrt(s)
            else:
                L[i][j] = s / L[j][j]
