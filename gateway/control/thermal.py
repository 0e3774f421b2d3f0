"""Motor temperatures: a first-order thermal model per motor.

C dT/dt = k tau^2 - (T - T_ambient) / R: copper losses heat the motor, the housing cools
it towards the ambient temperature. At a steady torque tau the motor settles at
T_ambient + R k tau^2.
"""

from __future__ import annotations

import numpy as np


class ThermalModel:
    def __init__(
        self,
        n: int,
        ambient: float = 30.0,
        start: float = 33.0,
        capacity: float = 300.0,
        resistance: float = 0.5,
        loss: float = 0.05,
    ) -> None:
        if capacity <= 0 or resistance <= 0 or loss < 0:
            raise ValueError("thermal capacity and resistance must be > 0, loss >= 0")
        self.T = np.full(n, start, dtype=float)
        self.ambient, self.capacity, self.resistance, self.loss = (
            ambient,
            capacity,
            resistance,
            loss,
        )

    def update(self, tau: np.ndarray, dt: float) -> np.ndarray:
        self.T += (
            dt * (self.loss * tau * tau - (self.T - self.ambient) / self.resistance) / self.capacity
        )
        return self.T
