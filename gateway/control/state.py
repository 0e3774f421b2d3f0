"""The controller's state as the feedback topics publish it, copied out of the loop."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Final

import numpy as np

from schemas import JOINT_NAMES

from .modes import RunMode, Status

if TYPE_CHECKING:
    from .controller import Controller

N: Final = len(JOINT_NAMES)  # the document's joints, in its order


@dataclass
class State:
    """A snapshot for the feedback topics, copied out of the loop."""

    time: float = 0.0
    q: np.ndarray = field(default_factory=lambda: np.zeros(N))
    qd: np.ndarray = field(default_factory=lambda: np.zeros(N))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(N))
    status: str = Status.INIT.value
    run_mode: str = RunMode.POSITION.wire
    latest_queued_id: int = 0
    latest_finished_id: int = 0
    latest_errordrop_id: int = 0
    motor_status: list[str] = field(default_factory=lambda: ["OP"] * N)
    temperature: np.ndarray = field(default_factory=lambda: np.zeros(N))
    error_code: list[int] = field(default_factory=lambda: [0] * N)
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(12))
    ee_pose: list[float] = field(default_factory=list)
    torso_pose: list[float] = field(default_factory=list)
    error: str = ""


def snapshot(ctl: Controller, t: float, q: np.ndarray, qd: np.ndarray, wrench: np.ndarray) -> State:
    """Copy the controller's state for publication (call from the loop thread)."""
    goals = ctl.goals
    s = State(
        time=t,
        q=q.copy(),
        qd=qd.copy(),
        tau=ctl.torques.copy(),
        status=ctl.status.value,
        run_mode=ctl.mode.wire,
        latest_queued_id=goals.latest_queued,
        latest_finished_id=goals.latest_finished,
        latest_errordrop_id=goals.latest_errordrop,
        motor_status=list(ctl.motors.status),
        temperature=ctl.thermal.T.copy(),
        error_code=list(ctl.error_code),
        wrench=wrench.copy(),
        error=ctl.error,
    )
    s.ee_pose = ctl.kin.ee_pose(q)
    s.torso_pose = ctl.kin.torso_pose(q)
    return s
