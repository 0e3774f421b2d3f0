"""External joint torques from a generalized-momentum observer.

With p = M(q) qdot, the momentum obeys p' = tau + C(q, qdot)^T qdot - g(q) - b qdot +
tau_ext (b: the joints' viscous friction, known from the model). The observer

    r(t) = K_O ( p(t) - p(0) - integral_0^t (tau + C^T qdot - g - b qdot + r) ds )

converges to tau_ext with time constant 1 / K_O, using no joint acceleration. A collision
is a residual above its threshold.
"""

from __future__ import annotations

import numpy as np


class MomentumObserver:
    def __init__(self, n: int, gain: float, friction: np.ndarray) -> None:
        if gain <= 0:
            raise ValueError(f"observer gain must be > 0, got {gain}")
        self.gain = gain
        self.friction = friction
        self.r = np.zeros(n)
        self._integral = np.zeros(n)
        self._p0: np.ndarray | None = None

    def reset(self) -> None:
        self._p0 = None
        self.r[:] = 0.0

    def update(
        self,
        M: np.ndarray,
        ctv: np.ndarray,
        g: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        p = M @ qd
        if self._p0 is None:
            self._p0 = p.copy()
            self._integral[:] = 0.0
        self._integral += (tau + ctv - g - self.friction * qd + self.r) * dt
        self.r[:] = self.gain * (p - self._p0 - self._integral)
        return self.r
