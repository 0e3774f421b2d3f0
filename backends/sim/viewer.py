"""MuJoCo's own viewer on the running simulation (``rgw sim --viewer``).

The passive viewer draws on a thread of its own; the 1 kHz loop only hands it the state,
at most ``fps`` times a second of wall time (``sync`` copies the simulation's data
under the viewer's lock, some tens of microseconds; rendering never runs on the loop's
thread). Closing the window stops the drawing, not the robot.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any


def no_display() -> str:
    """Why no window can open here ("" when one can)."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display ($DISPLAY and $WAYLAND_DISPLAY are not set)"
    return ""


class Viewer:
    """The passive viewer on ``backend``'s model and data, synced from its loop."""

    def __init__(self, backend: Any, fps: float = 30.0) -> None:
        import mujoco.viewer

        robot = backend.robot
        self.handle = mujoco.viewer.launch_passive(
            robot.model, robot.data, show_left_ui=False, show_right_ui=False
        )
        self.period = 1.0 / fps
        self._next = 0.0
        backend.on_cycle(self._hook)

    def _hook(self, _robot: Any) -> None:
        now = time.perf_counter()
        if now < self._next:
            return
        self._next = now + self.period
        if self.handle.is_running():
            self.handle.sync()

    def close(self) -> None:
        self.handle.close()
