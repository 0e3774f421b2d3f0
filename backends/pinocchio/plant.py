"""The 20 joints integrated with Pinocchio: a second plant for the controller core.

No contacts, no base, no tools: the arms, torso and neck of the robot description as a
rigid multibody, the tools' mass rigid on the wrists (the controller's own model, so the
controller and the plant agree by construction, as on a well-identified robot). Each
step (period ``dt``):

* forward dynamics by the articulated-body algorithm, armature included:
  qdd = ABA(q, v, tau + tau_ext - D v), with D the joints' viscous friction;
* semi-implicit Euler: v <- v + dt qdd, then q <- q + dt v (the new velocity), which
  keeps the energy of an undamped oscillator bounded where explicit Euler lets it grow;
* the joints' ranges are hard stops: a joint that reaches one stays there and loses
  the velocity that pushed it;
* disabled motors: the brakes hold every joint where it is (v = 0).

``push`` adds an external joint torque (a collision, a hand on the arm), which the
controller's momentum observer sees as such.

>>> plant = PinocchioPlant(kin.model, home)               # doctest: +SKIP
>>> t, q, qd, wrench = plant.read(); plant.write(tau, True); plant.step()
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from schemas import JOINT_NAMES

N = len(JOINT_NAMES)


class PlantError(ValueError):
    """A plant built against the rules (its model, period or start)."""


class PinocchioPlant:
    """``model`` is a Pinocchio model of the 20 joints in the document's order; ``home``
    the start positions (rad); ``dt`` the period (s)."""

    def __init__(self, model: pin.Model, home: np.ndarray, dt: float = 0.001) -> None:
        if not 1e-4 <= dt <= 0.01:
            raise PlantError(f"dt must be in [1e-4, 1e-2] s, got {dt}")
        if model.nq != N or model.nv != N:
            raise PlantError(f"the model must have the {N} joints (nq = nv = {N}), got {model.nq}")
        home = np.asarray(home, dtype=float)
        if home.shape != (N,):
            raise PlantError(f"home takes {N} positions, got shape {home.shape}")
        self.model = model
        self.data = model.createData()
        self.dt = dt
        self.lower = model.lowerPositionLimit.copy()
        self.upper = model.upperPositionLimit.copy()
        if np.any(home < self.lower) or np.any(home > self.upper):
            raise PlantError("home must lie within the joints' ranges")
        self.friction = model.damping.copy()
        self.q = home.copy()
        self.v = np.zeros(N)
        self.external = np.zeros(N)  # Nm, added to the motors' torques (push/release)
        self.applied = np.zeros(N)
        self.enabled = True
        self._t = 0.0
        self._q = np.zeros(N)
        self._qd = np.zeros(N)
        self._wrench = np.zeros(12)  # nothing touches the tools: no contacts here

    @property
    def time(self) -> float:
        return self._t

    def read(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        self._q[:] = self.q
        self._qd[:] = self.v
        return self._t, self._q, self._qd, self._wrench

    def write(self, tau: np.ndarray, enabled: bool) -> None:
        self.enabled = enabled
        if enabled:
            self.applied[:] = tau
        else:
            self.applied[:] = 0.0

    def step(self) -> None:
        dt = self.dt
        if self.enabled:
            u = self.applied + self.external - self.friction * self.v
            qdd = pin.aba(self.model, self.data, self.q, self.v, u)
            self.v += dt * qdd
            self.q += dt * self.v
            low, high = self.q < self.lower, self.q > self.upper
            if low.any() or high.any():  # a hard stop takes the velocity into it
                np.clip(self.q, self.lower, self.upper, out=self.q)
                self.v[low & (self.v < 0)] = 0.0
                self.v[high & (self.v > 0)] = 0.0
        else:
            self.v[:] = 0.0
        self._t += dt

    def base_acceleration(self) -> None:
        """A fixed base: the arms feel standard gravity."""
        return None

    # --- the world acting on the robot (tests) -----------------------------------------

    def push(self, joint: str, torque: float) -> None:
        """An external torque (Nm) on ``joint`` until :meth:`release`."""
        self.external[JOINT_NAMES.index(joint)] = torque

    def release(self) -> None:
        self.external[:] = 0.0
