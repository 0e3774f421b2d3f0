"""The gravity the arms feel on a moving base: the base's acceleration, as gravity.

The controller's Pinocchio model is fixed-base: its root is the base frame B. On a base
with specific force f = R^T (a_0 - g) at its origin (what an accelerometer there reads;
(0, 0, 9.81) at rest) and angular acceleration w' (both in B), the joints obey the
fixed-base equations with the root's spatial acceleration (f, w') in place of -g: in
Pinocchio, ``model.gravity = -(f, w')`` (RNEA starts from a_0 = -gravity), so

    M(q) qdd + C(q, qd) qd + g_B(q) = tau + tau_ext,   g_B = RNEA(q, 0, 0; a_0 = (f, w')).

Neglected: the base's angular velocity w in the links' velocity products (the
w x (w x p) and 2 w x p' accelerations of a link at p moving at p'). Turning at 1 rad/s
with the torso's centre of mass ~0.3 m from the base's origin they are ~0.3 m/s^2, a
tenth of the braking, centripetal and rocking accelerations (f, w') includes.

Without it the inertial torques of the tall torso chain under braking, turning or the
chassis rocking on its wheels read as external torques to the momentum observer, and an
ordinary base command is taken for a collision. Only the observer uses g_B: the motors'
gravity compensation keeps standard gravity, so no loop closes through the base's motion.

(f, w') is not filtered: the observer must cancel the joints' momentum change step by
step, and the rocking terms are large (w' = 5 rad/s^2 about y is ~200 Nm on ANKLE) and
change sign within milliseconds as the wheels' contacts chatter; a 5 ms low-pass left
40 Nm residuals in the simulator, the raw values (of the step that produced this cycle's
joint velocities) leave ~5 Nm. A fixed-base plant reports none and g_B = g(q).
"""

from __future__ import annotations

import numpy as np

from .kinematics import Kinematics


class InertialGravity:
    """Hands the base's acceleration to ``kin`` each cycle (see the module's docstring)."""

    def __init__(self, kin: Kinematics) -> None:
        self.kin = kin

    def update(self, acceleration: np.ndarray | None) -> None:
        """One cycle's (f, w') (6 values, base frame), or None (a fixed base)."""
        if acceleration is not None:
            self.kin.set_base_gravity(acceleration)
