"""``robot.state``: the controller's state as numpy arrays, with its age.

Built from the newest ``/feedback/robot_server_state``. The client refuses to act on
state older than ``max_state_age`` (a :func:`connect` argument, 0.5 s by default):
reading ``robot.state`` then raises StaleState instead of returning old numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from schemas import JOINT_NAMES, MOTION_GROUPS, RobotServerState

if TYPE_CHECKING:  # numpy is imported on first use: a third of `import gateway.client`
    import numpy as np
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RobotState:
    """One RobotServerState, typed. Arrays of 20 follow ``names`` (the joint order);
    poses are [x, y, z, qw, qx, qy, qz] (m, unit quaternion); wrenches [fx, fy, fz, tx,
    ty, tz] (N, Nm); ``torso_pose`` is [x, z, ry] (m, m, rad)."""

    stamp_ns: int  #: the backend's clock
    received: float  #: time.monotonic() when it arrived here
    status: str  #: Running, Init, Error, Idle
    run_mode: str  #: Position, Drag, Impedance, Sleep
    queued_id: int
    finished_id: int
    errordrop_id: int
    q: Array  #: joint positions, rad
    dq: Array  #: joint velocities, rad/s
    tau: Array  #: joint torques, Nm
    left_pose: Array
    right_pose: Array
    torso_pose: Array
    left_wrench: Array
    right_wrench: Array
    motor_status: tuple[str, ...]
    motor_temperature: Array  #: deg C
    motor_error_code: npt.NDArray[np.int64]
    names: tuple[str, ...] = field(default=JOINT_NAMES)

    @property
    def age(self) -> float:
        """Seconds since this state arrived."""
        return time.monotonic() - self.received

    def joints(self, group: str) -> Array:
        """The positions of a motion group (``Primary``, ``Torso`` ...), in its order."""
        idx = [self.names.index(n) for n in MOTION_GROUPS[group]]
        return self.q[idx]

    @classmethod
    def of(cls, msg: RobotServerState, received: float) -> RobotState:
        import numpy as np

        def arr(xs: list[float], n: int) -> Array:
            a = np.zeros(n)
            a[: min(n, len(xs))] = xs[:n]
            a.setflags(write=False)
            return a

        ee = arr(msg.ee_pose, 14)
        force = arr(msg.force_sensor, 12)
        return cls(
            stamp_ns=msg.timestamp,
            received=received,
            status=msg.status,
            run_mode=msg.run_mode,
            queued_id=msg.latest_queued_id,
            finished_id=msg.latest_finished_id,
            errordrop_id=msg.latest_errordrop_id,
            q=arr(msg.joint_position, 20),
            dq=arr(msg.joint_velocity, 20),
            tau=arr(msg.joint_torque, 20),
            left_pose=ee[:7],
            right_pose=ee[7:],
            torso_pose=arr(msg.torso_pose_X_Z_RY, 3),
            left_wrench=force[:6],
            right_wrench=force[6:],
            motor_status=tuple(msg.motor_status),
            motor_temperature=arr(msg.motor_temperature, 20),
            motor_error_code=np.asarray(msg.motor_error_code, dtype=np.int64),
        )
