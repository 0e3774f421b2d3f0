"""The robot's cameras, as data: where each one sits, what it sees, what it publishes.

Six cameras (section 5 of the document):

- ``left_eye``, ``right_eye``: the head's stereo pair on the ``head`` body (NECK1 turns
  it, NECK2 tilts it), 6 cm apart, looking forward and 25 degrees down; colour only.
- ``orbbec_front``, ``orbbec_rear``: RGB-D cameras on the chassis, 0.25 m above the
  floor, tilted 15 degrees down, looking forward and backward.
- ``camera_l``, ``camera_r``: RGB-D cameras on the back of each wrist flange (J7 turns
  them), looking along the tool axis at the fingers and beyond.

Poses are those of each camera's *link* frame in its parent body (x forward, y left, z
up, REP 103): ``pos`` in m and ``rpy`` (roll, pitch, yaw in rad, applied as
R = Rz(yaw) Ry(pitch) Rx(roll)). The frames named in image headers are the *optical*
frames (ruling 21): z forward, x right, y down, at the same point (see
:func:`optical_rotation`). Depth is registered to colour: one pose, one set of
intrinsics per camera.

``fovy`` is MuJoCo's vertical field of view (degrees); the horizontal one follows the
image's aspect ratio (square pixels). Resolution and rate are defaults, changeable at
start-up (:func:`parse_overrides`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Final

import mujoco
import numpy as np


class CameraConfigError(ValueError):
    """A camera setting that breaks a rule (the message names the camera and the rule)."""


@dataclass(frozen=True)
class Stream:
    """What one camera publishes: the topic, its kind and the header's frame id."""

    topic: str
    kind: str  # "rgb", "depth", "info", "resize", "jpeg", "calib"
    frame_id: str = ""


@dataclass(frozen=True)
class CameraSpec:
    """One camera: its mount, optics, default resolution and rate, and its topics.

    ``depth`` is the depth sensor's range ``(min, max)`` in m (None: colour only); a
    pixel outside it reads 0 (no return, ruling 20).
    """

    name: str
    parent: str
    pos: tuple[float, float, float]
    rpy: tuple[float, float, float]
    fovy: float
    width: int
    height: int
    rate: float
    streams: tuple[Stream, ...]
    depth: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        check_mode(self.name, self.width, self.height, self.rate)
        if not 10.0 <= self.fovy <= 160.0:
            raise CameraConfigError(f"{self.name}: fovy must be in [10, 160] deg, got {self.fovy}")
        if self.depth is not None and not 0 < self.depth[0] < self.depth[1] <= 65.535:
            raise CameraConfigError(
                f"{self.name}: depth range must satisfy 0 < min < max <= 65.535 m "
                "(16-bit millimetres)"
            )

    def stream(self, kind: str) -> Stream | None:
        return next((s for s in self.streams if s.kind == kind), None)

    @property
    def topics(self) -> tuple[str, ...]:
        return tuple(s.topic for s in self.streams)


MAX_SIDE: Final = 1920  # px
#: The largest frame, 1920x1200: an rgb8 image of it is 6.9 MB, and the gateway's Zenoh
#: session (which routes the renderer's frames) drops messages from about 14 MB on
#: while reassembling them (measured with zenoh 1.10 and the gateway's 1 MiB setting).
MAX_PIXELS: Final = 1920 * 1200
MAX_RATE: Final = 60.0  # Hz


def check_mode(name: str, width: int, height: int, rate: float) -> None:
    if not (16 <= width <= MAX_SIDE and 16 <= height <= MAX_SIDE):
        raise CameraConfigError(
            f"{name}: size must be 16..{MAX_SIDE} px on each side, got {width}x{height}"
        )
    if width * height > MAX_PIXELS:
        raise CameraConfigError(
            f"{name}: at most {MAX_PIXELS} pixels (1920x1200), got {width}x{height}"
        )
    if not (math.isfinite(rate) and 0.1 <= rate <= MAX_RATE):
        raise CameraConfigError(f"{name}: rate must be in [0.1, {MAX_RATE:g}] Hz, got {rate}")


def _eye(side: str) -> CameraSpec:
    s = 1.0 if side == "left" else -1.0
    name = f"{side}_eye"
    return CameraSpec(
        name=name,
        parent="head",
        pos=(0.085, s * 0.03, 0.08),
        # tilted 25 degrees down in the head, so that with the head's home pitch the
        # hands in front of the chest are in view
        rpy=(0.0, math.radians(25.0), 0.0),
        fovy=70.0,
        width=640,
        height=480,
        rate=15.0,
        streams=(
            Stream(f"/camera/{name}", "rgb", name),
            Stream(f"/camera/{name}_resize", "resize", f"{name}_resize"),
        ),
    )


def _orbbec(side: str) -> CameraSpec:
    front = side == "front"
    return CameraSpec(
        name=f"orbbec_{side}",
        parent="base",
        pos=(0.305 if front else -0.305, 0.0, 0.25),
        rpy=(0.0, math.radians(15.0), 0.0 if front else math.pi),
        fovy=58.0,
        width=640,
        height=480,
        rate=15.0,
        depth=(0.15, 10.0),
        streams=(
            Stream(f"/orbbec/{side}/rgb", "rgb", f"chassis_camera_{side}_link"),
            Stream(f"/orbbec/{side}/depth", "depth", f"chassis_depth_{side}_link"),
            Stream(f"/orbbec/{side}/camera_info", "info", f"chassis_camera_{side}_link"),
        ),
    )


def _wrist(side: str) -> CameraSpec:
    cam = "camera_l" if side == "left" else "camera_r"
    return CameraSpec(
        name=cam,
        parent=f"{side}_flange",
        # on the back of the flange (+x; the palm faces -x), looking along the tool
        # axis (-z) and 15 degrees towards it, so the fingers and what they grasp are
        # in view; image up is away from the tool
        pos=(0.06, 0.0, -0.02),
        rpy=(0.0, math.pi / 2 + math.radians(15.0), 0.0),
        fovy=58.0,
        width=640,
        height=480,
        rate=15.0,
        depth=(0.07, 2.0),
        streams=(
            Stream(f"/{cam}/color/image_rect_raw", "rgb", f"{cam}_color_optical_frame"),
            Stream(f"/{cam}/depth/image_rect_raw", "depth", f"{cam}_depth_optical_frame"),
            Stream(f"/{cam}/color/camera_info", "info", f"{cam}_color_optical_frame"),
        ),
    )


#: The stereo pair's own topics: both eyes side by side as JPEG, and the calibration.
STEREO_STREAMS: Final = (
    Stream("/camera/kfc_compressed", "jpeg", "kfc_compressed"),
    Stream("/camera/kfc_calib_data", "calib", ""),
)
RIG: Final[tuple[CameraSpec, ...]] = (
    _eye("left"),
    _eye("right"),
    _orbbec("front"),
    _orbbec("rear"),
    _wrist("left"),
    _wrist("right"),
)
BY_NAME: Final = {c.name: c for c in RIG}
#: Every topic the cameras publish (16 of the document and 2 simulator extras).
TOPICS: Final = frozenset([t for c in RIG for t in c.topics] + [s.topic for s in STEREO_STREAMS])


# --- geometry ------------------------------------------------------------------------


def rpy_matrix(rpy: Iterable[float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): the link frame's axes (columns) in the parent."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


#: The optical frame's axes in the link frame: z_opt = x_link (forward), x_opt = -y_link
#: (right), y_opt = -z_link (down).
LINK_TO_OPTICAL: Final = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: MuJoCo's camera frame in the optical frame: x right, y up, looking along -z.
OPTICAL_TO_MUJOCO: Final[np.ndarray] = np.diag([1.0, -1.0, -1.0])


def optical_rotation(spec: CameraSpec) -> np.ndarray:
    """The optical frame's axes (columns) in the parent body: R_parent_link @ R_link_opt."""
    out: np.ndarray = rpy_matrix(spec.rpy) @ LINK_TO_OPTICAL
    return out


def mujoco_rotation(spec: CameraSpec) -> np.ndarray:
    """The MuJoCo camera frame's axes (columns) in the parent body."""
    out: np.ndarray = optical_rotation(spec) @ OPTICAL_TO_MUJOCO
    return out


def quat_wxyz(rot: np.ndarray) -> tuple[float, float, float, float]:
    """A rotation matrix as a unit quaternion (w, x, y, z) with w >= 0 (MuJoCo's
    ``mju_mat2Quat``)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).reshape(9))
    if q[0] < 0:
        q = -q
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def _v(xs: Iterable[float]) -> str:
    return " ".join(f"{float(x):.9g}" for x in xs)


def camera_pose(spec: CameraSpec) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The MuJoCo camera's position and orientation (w, x, y, z) in its parent body."""
    return np.array(spec.pos, dtype=float), quat_wxyz(mujoco_rotation(spec))


def frame_ids(spec: CameraSpec) -> tuple[str, ...]:
    """The optical frames that name this camera's images in their headers."""
    out = [st.frame_id for st in spec.streams if st.frame_id]
    if spec.name == "left_eye":  # the JPEG of the pair is the left eye's view, extended
        out += [st.frame_id for st in STEREO_STREAMS if st.frame_id]
    return tuple(dict.fromkeys(out))


def camera_mjcf(spec: CameraSpec, camera: bool = True) -> str:
    """``<camera>`` for the parent body's MJCF (unless not ``camera``), and a ``<site>``
    per optical frame its headers name (the frame tree, tf_static, the URDF and the
    controller's Pinocchio model take sites as frames)."""
    pos, quat = camera_pose(spec)
    opt = quat_wxyz(optical_rotation(spec))
    sites = "".join(
        f'<site name="{f}" pos="{_v(pos)}" quat="{_v(opt)}" size="0.005" group="5"/>'
        for f in frame_ids(spec)
    )
    cam = f'<camera name="{spec.name}" pos="{_v(pos)}" quat="{_v(quat)}" fovy="{spec.fovy:.9g}"/>'
    return (cam if camera else "") + sites


# --- start-up settings ------------------------------------------------------------------

_MODE_RE: Final = re.compile(
    r"^(?P<w>\d+)x(?P<h>\d+)(@(?P<hz>\d+(\.\d+)?))?$|^@(?P<only_hz>\d+(\.\d+)?)$"
)
#: Names ``--camera`` accepts besides the cameras': the resized eyes.
RESIZE: Final = "resize"


@dataclass(frozen=True)
class Rig:
    """The cameras as configured for one run, and the resized eyes' size."""

    cameras: tuple[CameraSpec, ...] = RIG
    #: the ``*_resize`` topics' size; None: half the eyes' (320x240 by default)
    resize_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        left, right = (
            next(c for c in self.cameras if c.name == n) for n in ("left_eye", "right_eye")
        )
        if (left.width, left.height, left.rate) != (right.width, right.height, right.rate):
            raise CameraConfigError(
                "left_eye, right_eye: the stereo pair must share size and rate "
                f"(got {left.width}x{left.height}@{left.rate:g} and "
                f"{right.width}x{right.height}@{right.rate:g}); use --camera eyes=WxH@HZ"
            )
        w, h = self.resize
        if not (4 <= w <= left.width and 4 <= h <= left.height):
            raise CameraConfigError(
                f"resize: size must be 4 px up to the eyes' {left.width}x{left.height}, got {w}x{h}"
            )
        if abs(w * left.height - h * left.width) > 0.01 * h * left.width:
            raise CameraConfigError(
                f"resize: {w}x{h} must keep the eyes' aspect ratio ({left.width}x{left.height}): "
                "a downscaled image, not a crop"
            )

    @property
    def resize(self) -> tuple[int, int]:
        if self.resize_size is not None:
            return self.resize_size
        eye = self.camera("left_eye")
        return (eye.width // 2, eye.height // 2)

    def camera(self, name: str) -> CameraSpec:
        return next(c for c in self.cameras if c.name == name)


def parse_overrides(items: Iterable[str], base: Rig | None = None) -> Rig:
    """Apply ``NAME=WxH@HZ`` settings (``@HZ`` or ``WxH`` alone also work) to the rig.

    NAME is a camera (``left_eye``, ``orbbec_front``, ``camera_l``, ...), ``eyes`` (both
    eyes), ``all``, or ``resize`` (the size of the ``*_resize`` topics; no rate). Raises
    CameraConfigError naming the setting and the rule.
    """
    rig = base or Rig()
    cams = {c.name: c for c in rig.cameras}
    resize = rig.resize_size
    groups: Mapping[str, tuple[str, ...]] = {
        "eyes": ("left_eye", "right_eye"),
        "all": tuple(cams),
    }
    for item in items:
        name, sep, mode = item.partition("=")
        name = name.strip()
        m = _MODE_RE.match(mode.strip())
        if not sep or m is None:
            raise CameraConfigError(
                f"--camera {item!r}: use NAME=WxH@HZ (e.g. left_eye=1280x720@30), "
                "NAME=WxH or NAME=@HZ"
            )
        w = int(m["w"]) if m["w"] else None
        h = int(m["h"]) if m["h"] else None
        hz_text = m["hz"] or m["only_hz"]
        hz = float(hz_text) if hz_text else None
        if name == RESIZE:
            if w is None or h is None or hz is not None:
                raise CameraConfigError(f"--camera {item!r}: resize takes a size only (resize=WxH)")
            resize = (w, h)
            continue
        targets = groups.get(name, (name,) if name in cams else ())
        if not targets:
            known = ", ".join([*cams, "eyes", "all", RESIZE])
            raise CameraConfigError(f"--camera {item!r}: unknown camera {name!r}; known: {known}")
        for t in targets:
            c = cams[t]
            new_w, new_h = (w, h) if w is not None and h is not None else (c.width, c.height)
            new_hz = hz if hz is not None else c.rate
            check_mode(f"--camera {item!r}", new_w, new_h, new_hz)
            cams[t] = replace(c, width=new_w, height=new_h, rate=new_hz)
    return Rig(cameras=tuple(cams[c.name] for c in rig.cameras), resize_size=resize)
