"""The control laws, one per run mode: from reference and state to joint torques.

* position (every joint): computed torque,
  tau = M (qdd_r + Kp (q_r - q) + Kd (qd_r - qd)) + h(q, qd),
  with Kp = omega_n^2, Kd = 2 zeta omega_n (omega_n = 50 rad/s, zeta = 1);
* joint impedance (arms): tau = K (q_r - q) - D qd + g(q);
* drag (arms): tau = g(q) - D_drag qd: gravity compensated, lightly damped;
* Cartesian impedance (arms): tau = J^T (K_x e - D_x xdot) + g(q)
  + N (k_n (q_home - q) - d_n qd), with e the tool pose error to the reference's
  forward kinematics and N = I - J^T J^+T the null-space projector;
* sleep: no torque (the motors are disabled; the plant's brakes hold the joints).

In the compliant modes the torso and neck stay in computed-torque position control,
and the arms' position error is kept out of it (the coupling terms of M would carry it
to the torso). Every law writes into ``tau`` in place: the loop allocates nothing.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from .kinematics import ARM_IDX, ARMS, Kinematics, pose_error
from .modes import RunMode

OMEGA_N: Final = 50.0  # rad/s, the computed-torque loop's natural frequency
KP: Final = OMEGA_N**2
KD: Final = 2.0 * OMEGA_N  # critically damped
ARM_JOINTS: Final = np.concatenate([ARM_IDX["left"], ARM_IDX["right"]])
DEFAULT_STIFFNESS: Final = np.array([150, 150, 100, 100, 30, 30, 30] * 2, float)
DEFAULT_DAMPING: Final = np.array([10, 10, 8, 8, 2, 2, 2] * 2, float)
DRAG_DAMPING: Final = 2.0  # Nm s/rad
CART_APPARENT_MASS: Final = 2.0  # kg: D_x = 2 zeta sqrt(K_x m)
NULL_STIFFNESS: Final = 5.0  # Nm/rad, the posture term towards home
NULL_DAMPING: Final = 0.5  # Nm s/rad


class Gains:
    """The compliant modes' gains, set by SetProperty."""

    def __init__(self) -> None:
        self.stiffness = DEFAULT_STIFFNESS.copy()
        self.damping = DEFAULT_DAMPING.copy()
        self.cart_stiffness = 500.0
        self.cart_damping_ratio = 0.7


class Laws:
    """Writes the torques of ``mode`` into ``tau`` (20 values) each cycle."""

    def __init__(self, kin: Kinematics, n: int) -> None:
        self.kin = kin
        self.gains = Gains()
        self._acc = np.zeros(n)

    def torques(
        self,
        mode: RunMode,
        tau: np.ndarray,
        q: np.ndarray,
        qd: np.ndarray,
        q_r: np.ndarray,
        qd_r: np.ndarray,
        qdd_r: np.ndarray,
        M: np.ndarray,
        h: np.ndarray,
        g: np.ndarray,
    ) -> None:
        err = q_r - q
        acc = self._acc
        np.add(qdd_r, KP * err + KD * (qd_r - qd), out=acc)
        if mode != RunMode.POSITION:
            # compliant arms are not servoed: their position error must not reach the
            # torso and neck through the coupling terms of M
            acc[ARM_JOINTS] = 0.0
        tau[:] = M @ acc + h
        gains = self.gains
        a = ARM_JOINTS
        if mode == RunMode.JOINT_IMPEDANCE:
            tau[a] = gains.stiffness * err[a] - gains.damping * qd[a] + g[a]
        elif mode == RunMode.DRAG:
            tau[a] = g[a] - DRAG_DAMPING * qd[a]
        elif mode == RunMode.CART_IMPEDANCE:
            self.cartesian(tau, q, qd, q_r, g)

    def cartesian(
        self, tau: np.ndarray, q: np.ndarray, qd: np.ndarray, q_r: np.ndarray, g: np.ndarray
    ) -> None:
        """The arms' Cartesian impedance towards the tool poses of ``q_r``."""
        kin = self.kin
        K = self.gains.cart_stiffness
        Kx = np.array([K, K, K, K / 10, K / 10, K / 10])
        Dx = 2.0 * self.gains.cart_damping_ratio * np.sqrt(Kx * CART_APPARENT_MASS)
        kin.forward(q_r)
        targets = {s: kin.tool_se3(s).copy() for s in ARMS}
        kin.forward(q)
        for side in ARMS:
            idx = ARM_IDX[side]
            J = kin.jacobian(q, side)[:, idx]
            e = pose_error(kin.tool_se3(side), targets[side])
            xd = J @ qd[idx]
            F = Kx * e - Dx * xd
            Jp = np.linalg.pinv(J, rcond=1e-3)
            null = (np.eye(7) - J.T @ Jp.T) @ (
                NULL_STIFFNESS * (kin.home[idx] - q[idx]) - NULL_DAMPING * qd[idx]
            )
            tau[idx] = J.T @ F + g[idx] + null
