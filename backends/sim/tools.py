"""Hands and grippers: their joint controllers and their state, in percent.

Hand joints are torque driven by the controller here: position mode is a PD on the
percent target mapped to the joint range, velocity mode moves that target at the
commanded rate, current mode applies the commanded share of the motor's torque.
Reported current is the share of the torque limit in use. A joint STALLs when it pushes
at its limit without moving and short of its target (a finger on an object), RUNNS
while moving, is IDLE in place; a tool that is not fitted reports UNKNOWN.
"""

from __future__ import annotations

from typing import Final

import mujoco
import numpy as np

from gateway.control.limits import clip
from gateway.robot.parts import FINGER_OPEN, GRIPPER_FORCE, GRIPPER_SPEED, HAND, HAND_SPEED
from schemas import HAND_JOINTS, IDLE, RUNNING, STALL

KP_HAND: Final = 3.0  # Nm/rad
KD_HAND: Final = 0.05
KP_GRIP: Final = 5000.0  # N/m
KD_GRIP: Final = 15.0


def _state(
    effort: np.ndarray,
    limit: np.ndarray,
    vel: np.ndarray,
    err: np.ndarray,
    moving: float,
    stalled: float,
    push: float = 0.95,
) -> list[int]:
    """STALL: pushing with at least ``push`` of the limit, not moving, short of the
    target (err, a share of the range); RUNNING: moving or short of it; else IDLE."""
    out = []
    for k in range(len(effort)):
        if abs(effort[k]) >= push * limit[k] and abs(vel[k]) < stalled and abs(err[k]) > 0.02:
            out.append(STALL)
        elif abs(vel[k]) > moving or abs(err[k]) > 0.02:
            out.append(RUNNING)
        else:
            out.append(IDLE)
    return out


class Hand:
    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, side: str) -> None:
        self.d = data
        p = f"{side}_hand"
        self.q = np.array([model.jnt_qposadr[model.joint(f"{p}_{h[1]}").id] for h in HAND])
        self.v = np.array([model.jnt_dofadr[model.joint(f"{p}_{h[1]}").id] for h in HAND])
        self.act = np.array([model.actuator(f"{p}_{h[1]}").id for h in HAND])
        self.lo = np.array([h[2][0] for h in HAND])
        self.hi = np.array([h[2][1] for h in HAND])
        self.tmax = np.array([h[3] for h in HAND])
        self.mode = np.zeros(6, dtype=int)
        self.target = np.zeros(6)  # joint angle targets, rad
        self.velocity = np.zeros(6)  # %/100 of HAND_SPEED
        self.current = np.zeros(6)  # share of the torque limit
        self.effort = np.zeros(6)

    def command(self, names: list[str], mode: int, values: list[float]) -> None:
        for name, value in zip(names, values, strict=True):
            k = HAND_JOINTS.index(name)
            self.mode[k] = mode
            if mode == 0:
                self.target[k] = self.lo[k] + value / 100.0 * (self.hi[k] - self.lo[k])
            elif mode == 1:
                self.velocity[k] = value / 100.0
                self.target[k] = self.d.qpos[self.q[k]]
            else:
                self.current[k] = value / 100.0

    def hold(self) -> None:
        """Stop moving (the whole robot holds): joints in velocity mode stop where
        their target is; position targets (reached at once) and grip currents stay, so
        a held object is not dropped."""
        self.velocity[:] = 0.0

    def update(self, dt: float) -> None:
        d = self.d
        q, qd = d.qpos[self.q], d.qvel[self.v]
        vel = self.mode == 1
        self.target[vel] = clip(
            self.target[vel] + self.velocity[vel] * HAND_SPEED * dt, self.lo[vel], self.hi[vel]
        )
        tau = KP_HAND * (self.target - q) - KD_HAND * qd
        cur = self.mode == 2
        tau[cur] = self.current[cur] * self.tmax[cur]
        self.effort = clip(tau, -self.tmax, self.tmax)
        d.ctrl[self.act] = self.effort

    def feedback(self) -> tuple[list[float], list[float], list[float], list[int]]:
        d = self.d
        q, qd = d.qpos[self.q], d.qvel[self.v]
        span = self.hi - self.lo
        pos = clip((q - self.lo) / span * 100.0, 0.0, 100.0)
        err = np.where(self.mode == 2, 0.0, self.target - q)
        state = _state(self.effort, self.tmax, qd, err, 0.05, 0.05)
        # velocity and current are magnitudes in percent of the joint's maximum, within
        # [0, 100] as the document gives them (the commands carry the sign)
        return (
            pos.tolist(),
            clip(np.abs(qd) / HAND_SPEED * 100.0, 0.0, 100.0).tolist(),
            clip(np.abs(self.effort) / self.tmax * 100.0, 0.0, 100.0).tolist(),
            state,
        )


class Gripper:
    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, side: str) -> None:
        self.d = data
        p = f"{side}_gripper"
        self.q = model.jnt_qposadr[model.joint(f"{p}_finger_a").id]
        self.v = model.jnt_dofadr[model.joint(f"{p}_finger_a").id]
        self.act = model.actuator(p).id
        self.goal = FINGER_OPEN  # opening, m
        self.target = FINGER_OPEN
        self.force = 0.0
        self.d.qpos[self.q] = FINGER_OPEN

    def command(self, percent: float) -> None:
        self.goal = (1.0 - percent / 100.0) * FINGER_OPEN

    def hold(self) -> None:
        """Stop the fingers' ramp where it is (the whole robot holds); a grip already
        squeezing keeps its force."""
        self.goal = self.target

    def update(self, dt: float) -> None:
        step = GRIPPER_SPEED * dt
        self.target += max(-step, min(step, self.goal - self.target))
        d = self.d
        s, sd = d.qpos[self.q], d.qvel[self.v]
        f = KP_GRIP * (self.target - s) - KD_GRIP * sd
        self.force = max(-GRIPPER_FORCE, min(GRIPPER_FORCE, f))
        d.ctrl[self.act] = self.force

    def feedback(self) -> tuple[list[float], list[int]]:
        s, sd = float(self.d.qpos[self.q]), float(self.d.qvel[self.v])
        pos = min(100.0, max(0.0, (1.0 - s / FINGER_OPEN) * 100.0))
        err = (self.goal - s) / FINGER_OPEN
        # a gripper squeezing a part holds it short of closed, pushing hard but not at its
        # limit (the fingers' own stiffness takes a share): a third of it is a grip
        state = _state(
            np.array([self.force]),
            np.array([GRIPPER_FORCE]),
            np.array([sd]),
            np.array([err]),
            0.002,
            0.005,
            push=0.33,
        )
        return [pos], state
