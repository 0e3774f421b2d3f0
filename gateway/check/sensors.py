"""Section 5, sensors: the IMU, the lidars, the cameras' images, intrinsics and the
stereo calibration, each with the frame id, units and sizes of the document and its
rulings (19-21)."""

from __future__ import annotations

import math

import msgspec

from schemas import ENDPOINTS, StereoCalibration

from .context import Context
from .fields import finite_within, frame, length, messages, ros_quaternion
from .registry import CheckFailed, Skip, check

S = "5. Sensors"
IMU = "/imu/chassis/refined"
LIDARS = ("/laser_scan/front", "/laser_scan/rear")
CALIB = "/camera/kfc_calib_data"
#: ruling 20: colour rgb8, depth 16UC1 (mm)
ENCODINGS = {"rgb8": 3, "16UC1": 2}


@check("sensors.imu", f"{S} (sensor_msgs/Imu, imu_chassis_link)")
def imu(ctx: Context) -> str:
    """The IMU is in imu_chassis_link with a unit quaternion, finite rates and forces,
    and 9-value covariances."""
    ctx.need(IMU)
    ms = messages(ctx.sample(IMU))
    for m in ms:
        frame(IMU, m, "imu_chassis_link")
        ros_quaternion(IMU, "orientation", m.orientation)
        for f in ("orientation", "angular_velocity", "linear_acceleration"):
            length(IMU, f"{f}_covariance", getattr(m, f"{f}_covariance"), 9)
        a, w = m.linear_acceleration, m.angular_velocity
        finite_within(IMU, "linear_acceleration", (a.x, a.y, a.z), -200, 200, "m/s^2")
        finite_within(IMU, "angular_velocity", (w.x, w.y, w.z), -50, 50, "rad/s")
    g = ms[-1].linear_acceleration
    return f"{len(ms)} messages; |a| {math.sqrt(g.x**2 + g.y**2 + g.z**2):.2f} m/s^2"


@check("sensors.lidars", f"{S} (sensor_msgs/LaserScan, laser_forward_link, laser_back_link)")
def lidars(ctx: Context) -> str:
    """Each scan is in its lidar's frame, has (angle_max - angle_min) / increment + 1
    ranges, each within [range_min, range_max] or inf / nan (no return)."""
    out = []
    for name in LIDARS:
        ctx.need(name)
        ms = messages(ctx.sample(name))
        expected = {
            "/laser_scan/front": "laser_forward_link",
            "/laser_scan/rear": "laser_back_link",
        }
        for m in ms:
            frame(name, m, expected[name])
            n = round((m.angle_max - m.angle_min) / m.angle_increment) + 1
            length(name, "ranges", m.ranges, n)
            bad = [r for r in m.ranges if math.isfinite(r) and not m.range_min <= r <= m.range_max]
            if bad:
                raise CheckFailed(
                    f"{name}: ranges {bad[:3]} outside [{m.range_min}, {m.range_max}] m"
                )
        out.append(f"{name.rsplit('/', 1)[1]} {len(ms[-1].ranges)} ranges")
    return ", ".join(out)


@check("sensors.images", f"{S}; rulings 20 and 21 (rgb8, 16UC1 mm, optical frames)")
def images(ctx: Context) -> str:
    """Every camera image served is in its frame id, rgb8 (colour) or 16UC1 (depth),
    with step x height bytes; the compressed pair is JPEG."""
    seen = []
    for e in ENDPOINTS:
        if e.qos != "image" or not ctx.available(e.name):
            continue
        s = ctx.sample(e.name)
        if not s.count:
            raise CheckFailed(f"{e.name}: no image in the sample")
        m = s.messages[-1]
        frame(e.name, m, e.frame_id)
        if e.type.endswith("CompressedImage"):
            if m.format != "jpeg" or m.data[:2] != b"\xff\xd8":
                raise CheckFailed(f"{e.name}: format {m.format!r}, not a JPEG")
        else:
            want = "16UC1" if "depth" in e.name else "rgb8"
            if m.encoding != want:
                raise CheckFailed(f"{e.name}: encoding {m.encoding!r}, {want} (ruling 20)")
            if m.step != m.width * ENCODINGS[want] or len(m.data) != m.step * m.height:
                raise CheckFailed(
                    f"{e.name}: {len(m.data)} bytes, step {m.step}, {m.width} x {m.height}"
                )
        seen.append(e.name)
    if not seen:
        raise Skip("the gateway serves no camera (unavailable)")
    return f"{len(seen)} image topics"


@check("sensors.camera_info", f"{S} (sensor_msgs/CameraInfo); ruling 21")
def camera_info(ctx: Context) -> str:
    """Every camera_info is in its frame with a positive size and focal lengths."""
    seen = 0
    for e in ENDPOINTS:
        if not e.type.endswith("CameraInfo") or not ctx.available(e.name):
            continue
        for m in messages(ctx.sample(e.name)):
            frame(e.name, m, e.frame_id)
            if m.width <= 0 or m.height <= 0 or m.k[0] <= 0 or m.k[4] <= 0:
                raise CheckFailed(f"{e.name}: {m.width} x {m.height}, fx {m.k[0]}, fy {m.k[4]}")
        seen += 1
    if not seen:
        raise Skip("the gateway serves no camera_info (unavailable)")
    return f"{seen} camera_info topics"


@check("sensors.calibration", f"{S} (kfc_calib_data JSON); ruling 19")
def calibration(ctx: Context) -> str:
    """The stereo calibration is JSON with left, right and stereo (R 9 values, T 3 in m,
    baseline = |T|)."""
    ctx.need(CALIB)
    m = messages(ctx.sample(CALIB))[-1]
    try:
        c = msgspec.json.decode(m.data, type=StereoCalibration)
    except msgspec.DecodeError as e:
        raise CheckFailed(f"{CALIB}: data is not the calibration JSON: {e}") from None
    length(CALIB, "stereo.R", c.stereo.R, 9)
    length(CALIB, "stereo.T", c.stereo.T, 3)
    t = math.sqrt(sum(x * x for x in c.stereo.T))
    if abs(t - c.stereo.baseline) > 1e-3:
        raise CheckFailed(f"{CALIB}: baseline {c.stereo.baseline} m, |T| {t:.4f} m")
    return f"baseline {c.stereo.baseline:.3f} m, {c.left.width} x {c.left.height}"
