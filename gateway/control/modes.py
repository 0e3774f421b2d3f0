"""Run modes and statuses of the controller, as str-valued enums.

The values are what the wire carries (``RobotServerState.status``) or what the
controller has always called its modes, so comparing with a plain string still works
and nothing on the wire changes.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Final


class RunMode(StrEnum):
    """How the arms are driven; the torso and neck stay in position control in every mode
    but sleep (see :mod:`gateway.control.laws`)."""

    POSITION = "position"
    JOINT_IMPEDANCE = "joint_impedance"
    DRAG = "drag"
    CART_IMPEDANCE = "cart_impedance"
    SLEEP = "sleep"

    @property
    def wire(self) -> str:
        """``RobotServerState.run_mode``: both impedance modes are ``Impedance``."""
        return _WIRE[self]


_WIRE: Final = {
    RunMode.POSITION: "Position",
    RunMode.JOINT_IMPEDANCE: "Impedance",
    RunMode.CART_IMPEDANCE: "Impedance",
    RunMode.DRAG: "Drag",
    RunMode.SLEEP: "Sleep",
}

#: SetProperty SwitchRunMode's values 0-3, in order.
SWITCH_RUN_MODES: Final = (
    RunMode.POSITION,
    RunMode.JOINT_IMPEDANCE,
    RunMode.DRAG,
    RunMode.CART_IMPEDANCE,
)


class Status(StrEnum):
    """``RobotServerState.status``."""

    INIT = "Init"
    IDLE = "Idle"
    RUNNING = "Running"
    ERROR = "Error"
