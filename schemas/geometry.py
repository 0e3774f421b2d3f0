"""geometry_msgs: points, quaternions (ROS order x, y, z, w), poses and twists."""

from __future__ import annotations

import msgspec

from ._base import Strict, check_finite_scalar, check_unit_quaternion, message
from .std import Header


@message("geometry_msgs/msg/Vector3")
class Vector3(Strict):
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@message("geometry_msgs/msg/Point")
class Point(Strict):
    """A position in metres."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@message("geometry_msgs/msg/Quaternion")
class Quaternion(Strict):
    """An orientation, ROS order (x, y, z, w); identity by default."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0

    def as_xyzw(self) -> tuple[float, float, float, float]:
        return (self.x, self.y, self.z, self.w)


@message("geometry_msgs/msg/Pose")
class Pose(Strict):
    position: Point = msgspec.field(default_factory=Point)
    orientation: Quaternion = msgspec.field(default_factory=Quaternion)


@message("geometry_msgs/msg/PoseStamped")
class PoseStamped(Strict):
    header: Header = msgspec.field(default_factory=Header)
    pose: Pose = msgspec.field(default_factory=Pose)


@message("geometry_msgs/msg/PoseWithCovariance")
class PoseWithCovariance(Strict):
    """A pose and its 6x6 row-major covariance (x, y, z, rot x, rot y, rot z)."""

    pose: Pose = msgspec.field(default_factory=Pose)
    covariance: list[float] = msgspec.field(default_factory=lambda: [0.0] * 36)


@message("geometry_msgs/msg/Twist")
class Twist(Strict):
    """Linear velocity (m/s) and angular velocity (rad/s)."""

    linear: Vector3 = msgspec.field(default_factory=Vector3)
    angular: Vector3 = msgspec.field(default_factory=Vector3)


@message("geometry_msgs/msg/TwistWithCovariance")
class TwistWithCovariance(Strict):
    twist: Twist = msgspec.field(default_factory=Twist)
    covariance: list[float] = msgspec.field(default_factory=lambda: [0.0] * 36)


def check_pose(field: str, pose: Pose) -> None:
    """A pose in a command: finite position, finite unit quaternion."""
    p, q = pose.position, pose.orientation
    for axis in ("x", "y", "z"):
        check_finite_scalar(f"{field}.position.{axis}", getattr(p, axis))
    check_unit_quaternion(f"{field}.orientation", q.as_xyzw())


@message("geometry_msgs/msg/Transform")
class Transform(Strict):
    """A rigid transform: translation (m) and rotation (unit quaternion, x y z w)."""

    translation: Vector3 = msgspec.field(default_factory=Vector3)
    rotation: Quaternion = msgspec.field(default_factory=Quaternion)


@message("geometry_msgs/msg/TransformStamped")
class TransformStamped(Strict):
    """The pose of ``child_frame_id`` in ``header.frame_id``."""

    header: Header = msgspec.field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = msgspec.field(default_factory=Transform)


@message("tf2_msgs/msg/TFMessage")
class TFMessage(Strict):
    """``/tf`` and ``/tf_static``: transforms of the frame tree."""

    transforms: list[TransformStamped] = msgspec.field(default_factory=list)
