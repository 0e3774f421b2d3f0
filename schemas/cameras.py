"""The head stereo pair's calibration, the JSON carried by ``/camera/kfc_calib_data``.

The topic's ROS type is std_msgs/String; its ``data`` is this document as JSON
(ruling 19). Pixel coordinates follow OpenCV and ROS: the centre of the top-left pixel
is (0, 0). A point X (m) in an eye's optical frame (z forward, x right, y down) is seen
at u = fx X/Z + cx, v = fy Y/Z + cy, after the plumb_bob distortion ``d``
(k1, k2, p1, p2, k3). ``stereo`` is OpenCV's stereoCalibrate convention:
x_right = R x_left + T (metres), ``baseline`` = |T|.

>>> import msgspec
>>> c = msgspec.json.decode(b'{"left": {"width": 640, "height": 480, "fx": 415.7, '
...     b'"fy": 415.7, "cx": 319.5, "cy": 239.5, "distortion_model": "plumb_bob", '
...     b'"d": [0, 0, 0, 0, 0]}, "right": {"width": 640, "height": 480, "fx": 415.7, '
...     b'"fy": 415.7, "cx": 319.5, "cy": 239.5, "distortion_model": "plumb_bob", '
...     b'"d": [0, 0, 0, 0, 0]}, "stereo": {"R": [1, 0, 0, 0, 1, 0, 0, 0, 1], '
...     b'"T": [-0.06, 0, 0], "baseline": 0.06}}', type=StereoCalibration)
>>> c.stereo.baseline
0.06
"""

from __future__ import annotations

import msgspec

from ._base import Lenient, struct

__all__ = ["EyeCalibration", "StereoCalibration", "StereoExtrinsics"]


@struct
class EyeCalibration(Lenient):
    """One eye's pinhole intrinsics (pixels) and distortion, for images of this size."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: str = "plumb_bob"
    #: k1, k2, p1, p2, k3
    d: list[float] = msgspec.field(default_factory=lambda: [0.0] * 5)


@struct
class StereoExtrinsics(Lenient):
    """The right eye's pose from the left: x_right = R x_left + T (R row-major, T in m)."""

    #: 3x3, row-major
    R: list[float]
    #: metres
    T: list[float]
    #: metres, |T|
    baseline: float


@struct
class StereoCalibration(Lenient):
    """The JSON document of ``/camera/kfc_calib_data`` (ruling 19)."""

    left: EyeCalibration
    right: EyeCalibration
    stereo: StereoExtrinsics
