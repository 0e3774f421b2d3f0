"""The simulated robot behind the narrow hardware interface: read, write, step.

A hardware backend implements the same three calls on the real robot's bus: ``read``
the joint state and wrist wrenches, ``write`` joint torques (or disable the motors, when
the brakes hold the joints), ``step`` one control period.

>>> robot = MujocoRobot(mjcf(), HOME)        # doctest: +SKIP
>>> t, q, qd, wrench = robot.read()
>>> robot.write(tau, enabled=True); robot.step()
"""

from __future__ import annotations

import mujoco
import numpy as np

from schemas import JOINT_NAMES

BRAKE_OMEGA = 100.0  # rad/s: engaged brakes hold the joints where they stopped
BRAKE_DAMPING = 2000.0  # Nm s/rad


class MujocoRobot:
    def __init__(self, xml: str, home: dict[str, float]) -> None:
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self.qadr = np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in JOINT_NAMES])
        self.dadr = np.array([self.model.jnt_dofadr[self.model.joint(n).id] for n in JOINT_NAMES])
        self.act = np.array([self.model.actuator(n).id for n in JOINT_NAMES])
        self.data.qpos[self.qadr] = [home[n] for n in JOINT_NAMES]
        mujoco.mj_forward(self.model, self.data)
        self.friction = self.model.dof_damping[self.dadr].copy()
        sensors = ["left_force", "left_torque", "right_force", "right_torque"]
        self._sens = np.concatenate(
            [
                np.arange(self.model.sensor(s).adr[0], self.model.sensor(s).adr[0] + 3)
                for s in sensors
            ]
        )
        # the chassis IMU's accelerometer and the base's free joint (floating base only)
        m = self.model
        accel = [i for i in range(m.nsensor) if m.sensor(i).name == "imu_accel"]
        self._accel = int(m.sensor_adr[accel[0]]) if accel else -1
        if self._accel >= 0:
            site = m.site("imu_chassis_link")
            p = m.site_pos[site.id].copy()  # in the base frame, axes aligned
            self._imu_p = p
            # w' x p = P w' (np.cross costs tens of us a call: a 3x3 product, one)
            self._imu_px = np.array([[0, p[2], -p[1]], [-p[2], 0, p[0]], [p[1], -p[0], 0]])
            self._base_dof = int(m.jnt_dofadr[m.joint("base").id])
        self._acc = np.zeros(6)
        self._q = np.zeros(len(JOINT_NAMES))
        self._qd = np.zeros(len(JOINT_NAMES))
        self._wrench = np.zeros(12)
        self._brake_q: np.ndarray | None = None
        self._brake_k = np.zeros(len(JOINT_NAMES))
        self.applied = np.zeros(len(JOINT_NAMES))

    @property
    def time(self) -> float:
        return float(self.data.time)

    def read(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Sim time (s), joint positions (rad), velocities (rad/s), wrist wrenches (left
        force, torque, right force, torque; N, Nm, in the sensor frames)."""
        d = self.data
        self._q[:] = d.qpos[self.qadr]
        self._qd[:] = d.qvel[self.dadr]
        self._wrench[:] = d.sensordata[self._sens]
        return float(d.time), self._q, self._qd, self._wrench

    def write(self, tau: np.ndarray, enabled: bool) -> None:
        """Joint torques (Nm) for the next step; disabled motors leave it to the brakes.

        A brake is a stiff spring to where the joint stopped, K = (100 rad/s)^2 M_jj,
        and a heavy viscous drag that MuJoCo integrates implicitly (so it is stable
        on the lightest joint)."""
        m, d = self.model, self.data
        if enabled:
            if self._brake_q is not None:
                self._brake_q = None
                m.dof_damping[self.dadr] = self.friction
                d.qfrc_applied[self.dadr] = 0.0
            self.applied[:] = tau
            d.ctrl[self.act] = tau
            return
        if self._brake_q is None:
            self._brake_q = d.qpos[self.qadr].copy()
            full = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, full)
            self._brake_k = BRAKE_OMEGA**2 * np.diag(full)[self.dadr]
            m.dof_damping[self.dadr] = BRAKE_DAMPING
        self.applied[:] = 0.0
        d.ctrl[self.act] = 0.0
        d.qfrc_applied[self.dadr] = self._brake_k * (self._brake_q - d.qpos[self.qadr])

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)

    def base_acceleration(self) -> np.ndarray | None:
        """The base's specific force at its origin and angular acceleration (base frame);
        None on a fixed base. The chassis IMU's accelerometer (noise-free, its site aligned
        with the base at p, 0.2 m above the origin) moved to the origin,
        f_0 = f_imu - w' x p - w x (w x p), and w' the free joint's acceleration (a
        hardware backend differentiates the gyro). mj_step computes both at the start of
        the last step: they lag one period."""
        if self._accel < 0:
            return None
        d, acc, i = self.data, self._acc, self._base_dof
        w, dw, p = d.qvel[i + 3 : i + 6], d.qacc[i + 3 : i + 6], self._imu_p
        acc[3:] = dw
        acc[:3] = d.sensordata[self._accel : self._accel + 3]
        acc[:3] -= self._imu_px @ dw  # w' x p
        acc[:3] -= (w @ p) * w - (w @ w) * p  # w x (w x p)
        return acc

    # --- for tests and the viewer: the world acting on the robot ----------------------

    def push(
        self,
        body: str,
        force: tuple[float, float, float],
        torque: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Apply an external force (N, world frame, at the body's centre of mass)."""
        b = self.model.body(body).id
        self.data.xfrc_applied[b, :3] = force
        self.data.xfrc_applied[b, 3:] = torque

    def release(self) -> None:
        self.data.xfrc_applied[:] = 0.0

    def site_pos(self, name: str) -> np.ndarray:
        return self.data.site_xpos[self.model.site(name).id].copy()
