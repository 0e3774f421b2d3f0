"""Safety: the thresholds that make a fault, checked each cycle.

In position control three things are faults, each scaled by the SafeLevel (level 0.5:
the thresholds below; a stricter level, lower thresholds: scale = 1.5 - level):

* a collision: the momentum observer's external torque estimate above
  :data:`COLLISION_NM` on a joint (error code 20);
* a tracking error: |q_r - q| above :data:`TRACKING_RAD` (code 20);
* a velocity error: |qd_r - qd| above :data:`VELOCITY_RAD_S` (code 10).

The observer runs in every mode (so it is converged when position control resumes),
but in the compliant modes pushing the arms is the point: nothing there is a fault.
What a fault does (stop, drop the queue, hold, Error until ClearError) is the
controller's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from schemas import JOINT_NAMES

from .kinematics import Kinematics
from .modes import RunMode
from .observer import MomentumObserver

#: Collision thresholds on the external torque estimate at SafeLevel 0.5 (Nm).
COLLISION_NM: Final = np.array([40, 40, 40, 30, 5, 5] + [12, 12, 10, 10, 4, 4, 4] * 2, float)
TRACKING_RAD: Final = 0.15  # position error that is a fault (code 20), at SafeLevel 0.5
VELOCITY_RAD_S: Final = 1.0  # velocity error that is a fault (code 10)
OBSERVER_GAIN: Final = 50.0  # 1/s: the observer's time constant is 20 ms
COLLISION_CODE: Final = 20
TRACKING_CODE: Final = 20
VELOCITY_CODE: Final = 10


@dataclass(frozen=True)
class Fault:
    """What went wrong (``why``), on which joint (index), with which error code."""

    why: str
    joint: int
    code: int


class Safety:
    """The observer and the thresholds of the ``n`` joints; ``friction`` (Nm s/rad) is the
    joints' viscous friction the observer models."""

    def __init__(self, kin: Kinematics, n: int, friction: np.ndarray, dt: float) -> None:
        self.kin = kin
        self.dt = dt
        self.observer = MomentumObserver(n, OBSERVER_GAIN, friction)

    def reset(self) -> None:
        self.observer.reset()

    def check(
        self,
        mode: RunMode,
        safe_level: float,
        q: np.ndarray,
        qd: np.ndarray,
        q_r: np.ndarray,
        qd_r: np.ndarray,
        tau: np.ndarray,
        M: np.ndarray,
        g: np.ndarray,
    ) -> Fault | None:
        """Update the observer with this cycle's torques; the fault, if any."""
        scale = 1.5 - safe_level  # stricter level, lower thresholds
        r = self.observer.update(M, self.kin.coriolis_t_v(q, qd), g, qd, tau, self.dt)
        if mode != RunMode.POSITION:
            return None
        over = np.abs(r) - COLLISION_NM * scale
        j = int(np.argmax(over))
        if over[j] > 0:
            return Fault(
                f"collision: {abs(r[j]):.1f} Nm external torque on {JOINT_NAMES[j]}",
                j,
                COLLISION_CODE,
            )
        err = np.abs(q_r - q)
        j = int(np.argmax(err))
        if err[j] > TRACKING_RAD * scale:
            return Fault(f"position error {err[j]:.3f} rad on {JOINT_NAMES[j]}", j, TRACKING_CODE)
        verr = np.abs(qd_r - qd)
        j = int(np.argmax(verr))
        if verr[j] > VELOCITY_RAD_S * scale:
            return Fault(
                f"velocity error {verr[j]:.3f} rad/s on {JOINT_NAMES[j]}", j, VELOCITY_CODE
            )
        return None
