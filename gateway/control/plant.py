"""The plant: what a backend implements for the 20 joints of the arms, torso and neck.

The controller core (:class:`gateway.control.core.RobotCore`) runs the same loop on any
plant: ``read`` the joint state, run one controller cycle, ``write`` the torques,
``step`` one control period. The MuJoCo simulation is one plant
(``backends.sim.robot.MujocoRobot``), a Pinocchio-integrated model another
(``backends.pinocchio.PinocchioPlant``); a hardware backend implements the same calls on
the robot's bus, its ``step`` waiting for the next period of its own clock.

>>> t, q, qd, wrench = plant.read()            # doctest: +SKIP
>>> plant.write(tau, enabled=True); plant.step()
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Plant(Protocol):
    """The 20 joints in the document's order (``schemas.JOINT_NAMES``).

    ``dt`` is the control period (s); ``friction`` the joints' viscous friction
    (Nm s/rad), which the momentum observer models; ``applied`` the torques the motors
    applied in the last step (Nm; zero while disabled), published as joint efforts.
    """

    dt: float
    friction: np.ndarray
    applied: np.ndarray

    @property
    def time(self) -> float:
        """The plant's clock (s): simulation time, or the robot's own time."""
        ...

    def read(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Time (s), joint positions (rad), velocities (rad/s) and the two wrist wrenches
        (left force, torque, right force, torque: 12 values, N and Nm, sensor frames).
        The arrays may be reused by the next call: copy what must outlive a cycle."""
        ...

    def write(self, tau: np.ndarray, enabled: bool) -> None:
        """Joint torques (Nm) for the next step; ``enabled=False`` disables the motors
        and lets the brakes hold the joints where they are."""
        ...

    def step(self) -> None:
        """Advance one control period."""
        ...

    def base_acceleration(self) -> np.ndarray | None:
        """How the base accelerates, in the base frame: its specific force at its origin,
        f = R^T (a - g) (m/s^2: what an accelerometer there reads, (0, 0, 9.81) at rest),
        then its angular acceleration w' (rad/s^2): 6 values, or None on a fixed base.
        The momentum observer takes them as gravity (:mod:`gateway.control.inertial`)."""
        ...
