"""Actions onto the robot through its own interface, so its limits and watchdogs apply.

The 20 joint targets go through one joint stream of the WholeBody group
(``StartJointStreaming``, then ``/control/streaming_command`` each frame): the
controller checks every frame, tracks it within the joints' velocity and acceleration
limits, and holds the robot if frames stop coming (the stream's watchdog, 0.2 s of
robot time). The end effectors' entries go to ``/control/gripper/*`` (closure %) or
``/control/hand/*`` (position mode, %), the base's to ``/control/cmd_vel`` (whose own
watchdog stops the base) and only while they ask for motion: a policy that never
drives the base sends it nothing.

A stream ends for reasons outside the actuator too (StopMove, a protective stop, a
motor drop-out, a new motion, the watchdog): the controller then reports the stream's
request_id as finished (``/feedback/robot_server_state``'s ``latest_finished_id``),
which :meth:`Actuator.ended` reads, and the actuator does not reopen it.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
import numpy.typing as npt

from gateway.client import Robot
from gateway.client.handles import Stream
from schemas.hands import HAND_JOINTS

from .layout import Layout

SERVER_STATE: Final = "/feedback/robot_server_state"
#: below this (m/s, rad/s) a base entry asks for no motion
BASE_DEADBAND: Final = 1e-3


class Actuator:
    """Sends action vectors of ``layout`` to ``robot``; a context manager."""

    def __init__(self, robot: Robot, layout: Layout, timeout: float = 30.0) -> None:
        self.robot, self.layout, self.timeout = robot, layout, timeout
        self.stream: Stream | None = None
        self.request_id = 0
        self.server = robot.subscribe(SERVER_STATE, keep=1)
        self._driving = False

    def open(self) -> Actuator:
        self.stream = self.robot.whole_body.stream(timeout=self.timeout).open()
        self.request_id = self.stream.request_id
        return self

    def ended(self) -> str:
        """Why the stream is over ("" while it runs): the robot's status or the stream
        finished."""
        st: Any = self.server.latest()
        if st is None:
            return ""
        if st.status in ("Error", "Init"):
            return f"the robot's status is {st.status} (a protective stop or a motor drop-out)"
        if self.request_id and st.latest_finished_id >= self.request_id:
            return (
                f"the joint stream (request {self.request_id}) was ended by the robot "
                "(StopMove, a new motion, a protective stop or its watchdog)"
            )
        return ""

    def protective(self) -> bool:
        """Whether the robot is in a protective stop or a motor drop-out now."""
        st: Any = self.server.latest()
        return st is not None and st.status in ("Error", "Init")

    def send(self, action: npt.NDArray[np.floating] | list[float]) -> None:
        """One frame: the joint targets, the end effectors, the base."""
        if self.stream is None:
            raise RuntimeError("the actuator is not open: use `with Actuator(...) as a:`")
        a = np.asarray(action, dtype=float)
        if a.shape != (self.layout.size,) or not np.isfinite(a).all():
            raise ValueError(f"an action has {self.layout.size} finite entries, got {a.shape}")
        self.stream.send(a[:20])
        # closures are % in [0, 100]; an ensembled average may come out a rounding
        # error past an end (100.00000000000001), which the interface would refuse
        tools = np.clip(a[20 : 20 + len(self.layout.tool_names)], 0.0, 100.0)
        if self.layout.end_effector == "grippers":
            for side, v in zip(("left", "right"), tools, strict=True):
                self.robot.publish(f"/control/gripper/{side}", {"position": [float(v)]})
        else:
            for k, side in enumerate(("left", "right")):
                values = [float(v) for v in tools[6 * k : 6 * k + 6]]
                self.robot.publish(
                    f"/control/hand/{side}", {"name": list(HAND_JOINTS), "mode": 0, "value": values}
                )
        vx, vy, wz = (float(v) for v in a[-3:])
        moving = max(abs(vx), abs(vy), abs(wz)) > BASE_DEADBAND
        if moving or self._driving:  # one zero twist after motion stops the base at once
            self.robot.publish(
                "/control/cmd_vel", {"linear": {"x": vx, "y": vy}, "angular": {"z": wz}}
            )
        self._driving = moving

    def close(self) -> None:
        if self._driving:
            self.robot.publish("/control/cmd_vel", {})
            self._driving = False
        if self.stream is not None:
            stream, self.stream = self.stream, None
            stream.close()
        self.server.close()

    def __enter__(self) -> Actuator:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
