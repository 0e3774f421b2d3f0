"""How fast a stop may bring the arms to rest: the robot description's joint limits
(gateway.robot.limits_from_description, SpeedRatio 1 and SafeLevel 0.5 scale them by
1), read from what the robot reports."""

from __future__ import annotations

from collections.abc import Sequence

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


def braking_time(speed: np.ndarray, idx: np.ndarray) -> float:
    """The longest time any joint of ``idx`` needs to come to rest from ``speed`` (one
    per joint of ``idx``) within the limits: v / a, plus a / j twice for the
    jerk-limited ends of the ramp."""
    a, j = LIMITS.acceleration[idx], LIMITS.jerk[idx]
    return float(np.max(np.abs(speed) / a + 2 * a / j))


def check_arms_stopped(samples: list[Sample], t_stop: float) -> dict[str, float]:
    """Each arm at rest from some time after ``t_stop`` to the last sample, within the
    braking time from its fastest speed after ``t_stop`` (plus :data:`SLACK`); returns
    the robot seconds each arm took. Raises AssertionError saying which arm and how
    long."""
    after = [(t, qd) for t, qd in samples if t >= t_stop]
    assert after, f"no sample after the stop at {t_stop:.3f} s"
    took = {}
    for side, idx in ARM_IDX.items():
        peak = np.max(np.abs(np.array([qd[idx] for _, qd in after])), axis=0)
        bound = braking_time(peak, idx) + SLACK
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
