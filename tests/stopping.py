"""How fast a stop may bring the arms to rest: the robot description's joint limits
(gateway.robot.limits_from_description, SpeedRatio 1 and SafeLevel 0.5 scale them by
1), read from what the robot reports."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from gateway.control.kinematics import ARM_IDX
from gateway.robot import HOME, limits_from_description

LIMITS = limits_from_description()
#: rad/s below which an arm joint counts as at rest
REST = 0.02
#: robot seconds for the stop to reach the controller and the physics to follow the
#: reference (a goal's query, one cycle, MuJoCo's tracking): not part of the deceleration
SLACK = 0.15
#: a MoveJoint target on BothArms (left then right) that keeps both arms moving for most
#: of a second from home: J1 0.8 rad forward, the elbow (J4) 0.7 rad open
BOTH_ARMS_FAR: Sequence[float] = [
    *(
        HOME[f"{side}_J{k}"] + {1: -0.8, 4: 0.7}.get(k, 0.0)
        for side in ("LEFT", "RIGHT")
        for k in range(1, 8)
    )
]

Sample = tuple[float, np.ndarray]  # robot time, the 20 joint velocities (rad/s)


def braking_time(speed: np.ndarray, idx: np.ndarray, speed_ratio: float = 1.0) -> float:
    """The longest time any joint of ``idx`` needs to come to rest from ``speed`` (one
    per joint of ``idx``) within the limits that SpeedRatio ``speed_ratio`` leaves
    (acceleration times r^2, jerk times r^3): v / a, plus a / j twice for the
    jerk-limited ends of the ramp."""
    r = speed_ratio
    a, j = LIMITS.acceleration[idx] * r**2, LIMITS.jerk[idx] * r**3
    return float(np.max(np.abs(speed) / a + 2 * a / j))


def check_arms_stopped(
    samples: list[Sample], t_stop: float, speed_ratio: float = 1.0, slack: float = SLACK
) -> dict[str, float]:
    """Each arm at rest from some time after ``t_stop`` to the last sample, within the
    braking time from its fastest speed after ``t_stop`` (plus ``slack``); returns
    the robot seconds each arm took. Raises AssertionError saying which arm and how
    long."""
    after = [(t, qd) for t, qd in samples if t >= t_stop]
    assert after, f"no sample after the stop at {t_stop:.3f} s"
    took = {}
    for side, idx in ARM_IDX.items():
        peak = np.max(np.abs(np.array([qd[idx] for _, qd in after])), axis=0)
        bound = braking_time(peak, idx, speed_ratio) + slack
        rest = None
        for t, qd in after:
            if np.max(np.abs(qd[idx])) >= REST:
                rest = None
            elif rest is None:
                rest = t
        assert rest is not None, f"the {side} arm never came to rest: {after[-1]}"
        took[side] = rest - t_stop
        assert took[side] <= bound, f"the {side} arm took {took[side]:.3f} s (at most {bound:.3f})"
    return took


class JointSamples:
    """(robot time, velocities) of every /feedback/joint message a client receives: what
    the robot says, for a robot in another process."""

    def __init__(self, robot: Any) -> None:
        self.samples: list[Sample] = []
        self._sub = robot.subscribe("/feedback/joint", self._on, keep=1)

    def _on(self, msg: Any) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.samples.append((t, np.asarray(msg.velocity, dtype=float)))

    @property
    def now(self) -> float:
        """The newest robot time heard (0 before the first message)."""
        return self.samples[-1][0] if self.samples else 0.0

    def both_arms_moving(self, fast: float = 0.2) -> bool:
        if not self.samples:
            return False
        qd = self.samples[-1][1]
        return all(float(np.max(np.abs(qd[idx]))) > fast for idx in ARM_IDX.values())

    def close(self) -> None:
        self._sub.close()


def settle_time(speed_ratio: float = 1.0) -> float:
    """Robot seconds after a stop by which both arms are surely at rest, from any speed
    the limits allow, with half a second at rest to see: what to record before
    :func:`check_arms_stopped`."""
    idx = np.concatenate(list(ARM_IDX.values()))
    top = LIMITS.velocity[idx] * speed_ratio
    return braking_time(top, idx, speed_ratio) + SLACK + 0.5
