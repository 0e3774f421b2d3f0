"""sensor_msgs: joint states, images, camera calibration, IMU and laser scans.

``uint8[]`` image data is ``bytes``: binary in MessagePack, base64 in JSON (docs/wire.md).
"""

from __future__ import annotations

import msgspec

from ._base import Strict, message
from .geometry import Quaternion, Vector3
from .std import Header


@message("sensor_msgs/msg/JointState")
class JointState(Strict):
    """Joint feedback: name[i] has position[i] (rad), velocity[i] (rad/s), effort[i] (Nm).

    On ``/feedback/joint`` the 20 joints come in the order of ``schemas.joints.JOINT_NAMES``;
    ranges are position [-pi, pi], velocity [-pi, pi], effort [-100, 100].
    """

    header: Header = msgspec.field(default_factory=Header)
    name: list[str] = msgspec.field(default_factory=list)
    position: list[float] = msgspec.field(default_factory=list)
    velocity: list[float] = msgspec.field(default_factory=list)
    effort: list[float] = msgspec.field(default_factory=list)


@message("sensor_msgs/msg/Image")
class Image(Strict):
    """An uncompressed image: ``data`` holds ``height`` rows of ``step`` bytes each.

    Encodings used here: ``rgb8`` (colour), ``16UC1`` (depth in millimetres), ``32FC1``
    (depth in metres).
    """

    header: Header = msgspec.field(default_factory=Header)
    height: int = 0
    width: int = 0
    encoding: str = ""
    is_bigendian: int = 0
    step: int = 0
    data: bytes = b""


@message("sensor_msgs/msg/CompressedImage")
class CompressedImage(Strict):
    """A compressed image; ``format`` is ``"jpeg"`` on ``/camera/kfc_compressed``."""

    header: Header = msgspec.field(default_factory=Header)
    format: str = ""
    data: bytes = b""


@message("sensor_msgs/msg/RegionOfInterest")
class RegionOfInterest(Strict):
    x_offset: int = 0
    y_offset: int = 0
    height: int = 0
    width: int = 0
    do_rectify: bool = False


@message("sensor_msgs/msg/CameraInfo")
class CameraInfo(Strict):
    """Pinhole intrinsics: K (3x3), R (3x3), P (3x4) row-major; D per distortion_model."""

    header: Header = msgspec.field(default_factory=Header)
    height: int = 0
    width: int = 0
    distortion_model: str = ""
    d: list[float] = msgspec.field(default_factory=list)
    k: list[float] = msgspec.field(default_factory=lambda: [0.0] * 9)
    r: list[float] = msgspec.field(default_factory=lambda: [0.0] * 9)
    p: list[float] = msgspec.field(default_factory=lambda: [0.0] * 12)
    binning_x: int = 0
    binning_y: int = 0
    roi: RegionOfInterest = msgspec.field(default_factory=RegionOfInterest)


@message("sensor_msgs/msg/Imu")
class Imu(Strict):
    """Orientation (quaternion x, y, z, w), angular velocity (rad/s), linear acceleration
    (m/s^2), each with a row-major 3x3 covariance."""

    header: Header = msgspec.field(default_factory=Header)
    orientation: Quaternion = msgspec.field(default_factory=Quaternion)
    orientation_covariance: list[float] = msgspec.field(default_factory=lambda: [0.0] * 9)
    angular_velocity: Vector3 = msgspec.field(default_factory=Vector3)
    angular_velocity_covariance: list[float] = msgspec.field(default_factory=lambda: [0.0] * 9)
    linear_acceleration: Vector3 = msgspec.field(default_factory=Vector3)
    linear_acceleration_covariance: list[float] = msgspec.field(default_factory=lambda: [0.0] * 9)


@message("sensor_msgs/msg/LaserScan")
class LaserScan(Strict):
    """A planar scan: angles in rad, times in s, ranges in m (``len(ranges)`` =
    ``(angle_max - angle_min) / angle_increment + 1``), intensities alongside."""

    header: Header = msgspec.field(default_factory=Header)
    angle_min: float = 0.0
    angle_max: float = 0.0
    angle_increment: float = 0.0
    time_increment: float = 0.0
    scan_time: float = 0.0
    range_min: float = 0.0
    range_max: float = 0.0
    ranges: list[float] = msgspec.field(default_factory=list)
    intensities: list[float] = msgspec.field(default_factory=list)
