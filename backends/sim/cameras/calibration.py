"""Calibration that describes exactly what MuJoCo renders: intrinsics, CameraInfo, stereo.

MuJoCo renders a camera through a symmetric perspective frustum: its vertical half-angle
is fovy/2, its horizontal extent follows the viewport's aspect ratio, and the optical
axis passes through the image centre. In pixel units, with the OpenCV / ROS convention
that the centre of the top-left pixel is (0, 0):

    fy = h / (2 tan(fovy / 2)),   fx = fy (square pixels),
    cx = (w - 1) / 2,             cy = (h - 1) / 2,

no distortion (plumb_bob, all zero), R = I, P = [K | 0]. A point (X, Y, Z) in the optical
frame (z forward, x right, y down) lands at u = fx X / Z + cx, v = fy Y / Z + cy.
Downscaling by an integer factor f (averaging f x f blocks) keeps the view: f' = f / s,
c' = (c + 1/2) / s - 1/2, which is what rendering directly at the smaller size gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gateway.robot.cameras import CameraSpec, Rig, optical_rotation
from schemas import CameraInfo, Header, Time
from schemas.cameras import EyeCalibration, StereoCalibration, StereoExtrinsics


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera without distortion: image size (px), focal lengths and principal
    point (px)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> Intrinsics:
        """What MuJoCo renders for a camera of vertical field of view ``fovy_deg``."""
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        if not 0.0 < fovy_deg < 180.0:
            raise ValueError(f"fovy must be in (0, 180) degrees, got {fovy_deg}")
        f = height / (2.0 * math.tan(math.radians(fovy_deg) / 2.0))
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @classmethod
    def of(
        cls, spec: CameraSpec, width: int | None = None, height: int | None = None
    ) -> Intrinsics:
        return cls.from_fovy(width or spec.width, height or spec.height, spec.fovy)

    @property
    def k(self) -> list[float]:
        """K, 3x3 row-major."""
        return [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]

    def p(self, tx: float = 0.0) -> list[float]:
        """P = [K | (tx, 0, 0)], 3x4 row-major (tx = -fx * baseline for a right stereo eye)."""
        return [self.fx, 0.0, self.cx, tx, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0]

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N, 2) of points (N, 3) in the optical frame (Z > 0)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        z = pts[:, 2]
        if np.any(z <= 0):
            raise ValueError("points must lie in front of the camera (Z > 0)")
        return np.stack([self.fx * pts[:, 0] / z + self.cx, self.fy * pts[:, 1] / z + self.cy], 1)


def camera_info(intr: Intrinsics, frame_id: str, stamp: Time) -> CameraInfo:
    """The CameraInfo of a rectified, undistorted camera (sensor_msgs conventions)."""
    return CameraInfo(
        header=Header(stamp=stamp, frame_id=frame_id),
        height=intr.height,
        width=intr.width,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=intr.k,
        r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p=intr.p(),
    )


def _eye(intr: Intrinsics) -> EyeCalibration:
    return EyeCalibration(
        width=intr.width,
        height=intr.height,
        fx=intr.fx,
        fy=intr.fy,
        cx=intr.cx,
        cy=intr.cy,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
    )


def stereo_calibration(rig: Rig) -> StereoCalibration:
    """The head pair's calibration (ruling 19): both eyes' intrinsics at their published
    size, and x_right = R x_left + T between their optical frames.

    Both eyes hang from the same body, so with R_l, R_r the optical frames' rotations
    and p_l, p_r their origins in that body: R = R_r^T R_l, T = R_r^T (p_l - p_r).
    """
    left, right = rig.camera("left_eye"), rig.camera("right_eye")
    if left.parent != right.parent:
        raise ValueError("the stereo pair must be mounted on one body")
    r_l, r_r = optical_rotation(left), optical_rotation(right)
    rot = r_r.T @ r_l
    t = r_r.T @ (np.array(left.pos) - np.array(right.pos))
    return StereoCalibration(
        left=_eye(Intrinsics.of(left)),
        right=_eye(Intrinsics.of(right)),
        stereo=StereoExtrinsics(
            R=[float(x) for x in rot.reshape(9)],
            T=[float(x) for x in t],
            baseline=float(np.linalg.norm(t)),
        ),
    )
