"""The robot as a demonstration sees it, over Zenoh with the SDK: the state vector of a
:class:`~gateway.demo.layout.Layout`, the cameras' pictures, and the robot's clock.

Frames are paced by the robot's clock, not the wall's: :meth:`Observer.tick` waits for
the joint feedback (200 Hz) stamped at or after the next ``1 / fps`` instant, so a
simulator that runs slower (a loaded machine) or faster than real time still gives one
frame per ``1 / fps`` of robot time. The other feeds (grippers or hands, odometry,
cameras) are the newest message of each when the frame is taken.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from gateway.client import Robot
from schemas.joints import JOINT_NAMES

from .layout import Camera, Layout, LayoutError

#: The cameras a demonstration can keep, by the name it gets in the dataset.
CAMERA_TOPICS: Final = {
    "left_eye": "/camera/left_eye",
    "right_eye": "/camera/right_eye",
    "left_eye_resize": "/camera/left_eye_resize",
    "right_eye_resize": "/camera/right_eye_resize",
    "camera_l": "/camera_l/color/image_rect_raw",
    "camera_r": "/camera_r/color/image_rect_raw",
    "orbbec_front": "/orbbec/front/rgb",
    "orbbec_rear": "/orbbec/rear/rgb",
}
JOINTS: Final = "/feedback/joint"
JOINT_QUEUE: Final = 400


def stamp_of(msg: Any) -> float:
    """A message's header stamp, in seconds of the robot's clock."""
    s = msg.header.stamp
    return float(s.sec) + 1e-9 * float(s.nanosec)


def rgb_of(msg: Any) -> npt.NDArray[np.uint8]:
    """A sensor_msgs/Image (rgb8) as H x W x 3."""
    if msg.encoding != "rgb8":
        raise LayoutError(f"a camera for a dataset must send rgb8, this one sends {msg.encoding}")
    rows = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
    return rows[:, : msg.width * 3].reshape(msg.height, msg.width, 3)


class Observer:
    """Subscribes to what a frame of ``end_effector`` and ``cameras`` needs."""

    def __init__(
        self, robot: Robot, end_effector: str = "grippers", cameras: Sequence[str] = ()
    ) -> None:
        unknown = [c for c in cameras if c not in CAMERA_TOPICS]
        if unknown:
            raise LayoutError(
                f"unknown camera {', '.join(unknown)}; cameras are {', '.join(CAMERA_TOPICS)}"
            )
        self.robot, self.end_effector = robot, end_effector
        self.camera_names = tuple(cameras)
        # two seconds of joint feedback queued: a frame late on a loaded machine still
        # gets the state of its own instant (tick)
        self.joints = robot.subscribe(JOINTS, keep=JOINT_QUEUE)
        self._last: Any = None
        kind = "gripper" if end_effector == "grippers" else "hand"
        self.tools = [
            robot.subscribe(f"/feedback/{kind}/{side}", keep=1) for side in ("left", "right")
        ]
        self.odom = robot.subscribe("/feedback/odom", keep=1)
        self.cameras = {c: robot.subscribe(CAMERA_TOPICS[c], keep=1) for c in cameras}
        self._layout: Layout | None = None

    def layout(self, timeout: float = 30.0) -> Layout:
        """The layout, once each camera has sent a picture (its size goes in info.json)."""
        if self._layout is None:
            cams = []
            for name, sub in self.cameras.items():
                msg = sub.latest() or sub.wait(timeout)
                cams.append(Camera(name, int(msg.width) // 2 * 2, int(msg.height) // 2 * 2))
            self._layout = Layout(self.end_effector, tuple(cams))
        return self._layout

    def now(self, timeout: float = 10.0) -> float:
        """The robot's clock: the newest joint feedback's stamp."""
        msg = self.joints.latest() or self.joints.wait(timeout)
        return stamp_of(msg)

    def tick(self, t: float, timeout: float = 10.0) -> Any:
        """The first joint feedback stamped at or after ``t`` (robot time, s), taken
        from the queue: a caller that fell behind gets the message of that instant, not
        the newest. Where samples were dropped (Zenoh drops state samples under
        congestion), the next one stands in."""
        if self._last is not None and stamp_of(self._last) >= t:
            return self._last
        while True:
            msg = self.joints.try_recv()
            if msg is None:
                msg = self.joints.recv(timeout)
            self._last = msg
            if stamp_of(msg) >= t:
                return msg

    def state(self, joints: Any | None = None) -> npt.NDArray[np.float64]:
        """The state vector from ``joints`` (or the newest joint feedback) and the newest
        of the other feeds (zeros for a feed that has sent nothing yet)."""
        js = joints if joints is not None else self.joints.latest()
        q = np.zeros(len(JOINT_NAMES))
        if js is not None:
            by_name = dict(zip(js.name, js.position, strict=False))
            q = np.array([by_name.get(n, 0.0) for n in JOINT_NAMES], dtype=float)
        per = 1 if self.end_effector == "grippers" else 6
        tools = []
        for sub in self.tools:
            m = sub.latest()
            tools.extend(list(m.position[:per]) if m is not None else [0.0] * per)
        o = self.odom.latest()
        base = [0.0, 0.0, 0.0]
        if o is not None:
            tw = o.twist.twist
            base = [tw.linear.x, tw.linear.y, tw.angular.z]
        return np.concatenate([q, np.asarray(tools, dtype=float), base])

    def images(self) -> dict[str, npt.NDArray[np.uint8]]:
        """Each camera's newest picture, cropped to the layout's (even) size."""
        layout = self.layout()
        out = {}
        for cam in layout.cameras:
            msg = self.cameras[cam.name].latest()
            out[cam.name] = np.ascontiguousarray(rgb_of(msg)[: cam.height, : cam.width])
        return out

    def close(self) -> None:
        for sub in (self.joints, *self.tools, self.odom, *self.cameras.values()):
            sub.close()
