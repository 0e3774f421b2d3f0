"""The swerve base: module control, the velocity and module commands, wheel odometry.

A Twist (vx, wz) becomes, for the module at (x_i, y_i), the velocity (vx - wz y_i,
wz x_i): its steering angle and wheel speed, with the angle kept in [-pi/2, pi/2] by
reversing the wheel. Commands are rate limited (LINEAR_ACCEL, ANGULAR_ACCEL), and a
watchdog brings the base to rest WATCHDOG_S after the last command.

Odometry inverts the same relation from the measured module states by least squares,
(vx, vy, wz) = argmin sum_i |(vx - wz y_i, vy + wz x_i) - v_i|^2, and integrates it;
it uses a wheel radius ODOM_SCALE off the true one, as a calibrated robot's odometry is,
so it drifts from the ground truth like real odometry (wheel slip adds to that).
"""

from __future__ import annotations

import math
from typing import Final

import mujoco
import numpy as np

from gateway.control.limits import clip
from gateway.robot.parts import DRIVE_TORQUE, MODULES, STEER_TORQUE, WHEEL_RADIUS

LINEAR_ACCEL: Final = 0.8  # m/s^2
ANGULAR_ACCEL: Final = 1.5  # rad/s^2
STEER_RATE: Final = 4.0  # rad/s
WATCHDOG_S: Final = 0.5
ODOM_SCALE: Final = 1.01  # the odometry's wheel radius, relative to the true one
HALF_PI: Final = math.pi / 2
MAX_WHEEL_SPEED: Final = 1.0  # m/s, the document's range of a module's wheel speed


def within_wheel_limit(vx: float, wz: float) -> tuple[float, float]:
    """The twist scaled down, as a whole, so that no wheel exceeds MAX_WHEEL_SPEED: the
    ratio vx / wz, so the path's curvature, is kept (a module at (x, y) runs at
    |(vx - wz y, wz x)|)."""
    fastest = max(math.hypot(vx - wz * y, wz * x) for _, x, y in MODULES)
    if fastest <= MAX_WHEEL_SPEED:
        return vx, wz
    k = MAX_WHEEL_SPEED / fastest
    return vx * k, wz * k


def module_command(vx: float, wz: float, prev_angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steering angles (rad, in [-pi/2, pi/2]) and wheel speeds (m/s) for a twist."""
    angles = prev_angles.copy()
    speeds = np.zeros(4)
    for i, (_, x, y) in enumerate(MODULES):
        vix, viy = vx - wz * y, wz * x
        v = math.hypot(vix, viy)
        if v < 1e-6:
            continue  # at rest a module keeps its angle
        a = math.atan2(viy, vix)
        if a > HALF_PI:
            a, v = a - math.pi, -v
        elif a < -HALF_PI:
            a, v = a + math.pi, -v
        angles[i], speeds[i] = a, v
    return angles, speeds


_A: Final = np.array([row for _, x, y in MODULES for row in ((1.0, 0.0, -y), (0.0, 1.0, x))])
_A_PINV: Final = np.linalg.pinv(_A)


def body_twist(angles: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """(vx, vy, wz) of the base from its modules' angles and wheel speeds."""
    b = np.empty(8)
    b[0::2] = speeds * np.cos(angles)
    b[1::2] = speeds * np.sin(angles)
    return _A_PINV @ b


class SwerveBase:
    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.m, self.d = model, data
        self.steer_q = np.array(
            [model.jnt_qposadr[model.joint(f"{n}_steer").id] for n, _, _ in MODULES]
        )
        self.steer_v = np.array(
            [model.jnt_dofadr[model.joint(f"{n}_steer").id] for n, _, _ in MODULES]
        )
        self.drive_v = np.array(
            [model.jnt_dofadr[model.joint(f"{n}_drive").id] for n, _, _ in MODULES]
        )
        self.steer_act = np.array([model.actuator(f"{n}_steer").id for n, _, _ in MODULES])
        self.drive_act = np.array([model.actuator(f"{n}_drive").id for n, _, _ in MODULES])
        self.mode = "twist"
        self.twist_target = np.zeros(2)  # vx, wz
        self.twist = np.zeros(2)  # rate limited
        self.angle_target = np.zeros(4)
        self.speed_target = np.zeros(4)
        self.angle_ref = np.zeros(4)
        self.speed_ref = np.zeros(4)
        self.last_command = -1e9
        self.odom = np.zeros(3)  # x, y, yaw in the odom frame
        self.odom_twist = np.zeros(3)

    # commands (any thread): plain assignments the loop picks up
    def command_twist(self, vx: float, wz: float, t: float) -> None:
        self.mode = "twist"
        self.twist_target = np.array([vx, wz])
        self.last_command = t

    def command_modules(self, angles: list[float], speeds: list[float], t: float) -> None:
        self.mode = "modules"
        self.angle_target = np.asarray(angles, float)
        self.speed_target = np.asarray(speeds, float)
        self.last_command = t

    def stop(self, t: float) -> None:
        """A protective stop: come to rest within the acceleration limits."""
        self.mode = "twist"
        self.twist_target = np.zeros(2)
        self.last_command = t

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """Steering angles (rad) and wheel speeds (m/s), as the motors report them."""
        return self.d.qpos[self.steer_q].copy(), self.d.qvel[self.drive_v] * WHEEL_RADIUS

    def reported(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`measured` within the document's ranges ([-pi/2, pi/2] rad, [-1, 1]
        m/s), as a motor driver saturates what it reports (a transient overshoot of the
        wheel's servo stays inside)."""
        angles, speeds = self.measured()
        return clip(angles, -HALF_PI, HALF_PI), clip(speeds, -MAX_WHEEL_SPEED, MAX_WHEEL_SPEED)

    def update(self, t: float, dt: float) -> None:
        idle = t - self.last_command > WATCHDOG_S
        if self.mode == "twist":
            target = np.zeros(2) if idle else self.twist_target
            target = np.array(within_wheel_limit(float(target[0]), float(target[1])))
            step = np.array([LINEAR_ACCEL, ANGULAR_ACCEL]) * dt
            self.twist += clip(target - self.twist, -step, step)
            self.twist[:] = within_wheel_limit(float(self.twist[0]), float(self.twist[1]))
            angles, speeds = module_command(
                float(self.twist[0]), float(self.twist[1]), self.angle_ref
            )
            self.angle_ref, self.speed_ref = angles, speeds
        else:
            speeds = np.zeros(4) if idle else self.speed_target
            self.speed_ref += clip(speeds - self.speed_ref, -LINEAR_ACCEL * dt, LINEAR_ACCEL * dt)
            self.angle_ref += clip(
                self.angle_target - self.angle_ref, -STEER_RATE * dt, STEER_RATE * dt
            )
            self.twist[:] = body_twist(self.angle_ref, self.speed_ref)[[0, 2]]
        d = self.d
        q, qd = d.qpos[self.steer_q], d.qvel[self.steer_v]
        err = self.angle_ref - q
        d.ctrl[self.steer_act] = clip(60.0 * err - 2.0 * qd, -STEER_TORQUE, STEER_TORQUE)
        # a wheel drives once its module points the right way (no scrubbing sideways)
        w_ref = self.speed_ref * clip(np.cos(err), 0.0, 1.0) / WHEEL_RADIUS
        w = d.qvel[self.drive_v]
        d.ctrl[self.drive_act] = clip(3.0 * (w_ref - w), -DRIVE_TORQUE, DRIVE_TORQUE)
        # odometry, from what the motors report
        angles, wheel = self.measured()
        v = body_twist(angles, wheel * ODOM_SCALE)
        yaw = self.odom[2]
        c, s = math.cos(yaw), math.sin(yaw)
        self.odom += dt * np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
        self.odom_twist = v
