"""The chassis IMU and the two planar lidars, from MuJoCo.

IMU: orientation from the site's frame (ROS order x, y, z, w), angular velocity and
specific force (gravity included: 9.81 m/s^2 up at rest) in the sensor frame, with
white noise of the standard deviations below, which the covariances state.

Lidar: LIDAR_RAYS rays over LIDAR_FOV in the sensor's plane, cast at once with
mj_multiRay against the world's geoms only (group 0, not the robot's own); ranges get
white noise; no return (or beyond RANGE_MAX) is +inf, as REP 117 has it.
"""

from __future__ import annotations

import math
from typing import Final

import mujoco
import numpy as np

GYRO_SIGMA: Final = 0.002  # rad/s
ACCEL_SIGMA: Final = 0.02  # m/s^2
ORIENT_SIGMA: Final = 0.001  # rad
LIDAR_FOV: Final = math.radians(270.0)
LIDAR_RAYS: Final = 541  # 0.5 degree apart
RANGE_MIN: Final = 0.05  # m
RANGE_MAX: Final = 12.0
RANGE_SIGMA: Final = 0.01
SCAN_HZ: Final = 10.0


class Imu:
    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, seed: int = 1) -> None:
        self.d = data
        self.quat = model.sensor("imu_quat").adr[0]
        self.gyro = model.sensor("imu_gyro").adr[0]
        self.accel = model.sensor("imu_accel").adr[0]
        self.rng = np.random.default_rng(seed)

    def read(self) -> tuple[list[float], list[float], list[float]]:
        s = self.d.sensordata
        w, x, y, z = s[self.quat : self.quat + 4]
        g = s[self.gyro : self.gyro + 3] + self.rng.normal(0, GYRO_SIGMA, 3)
        a = s[self.accel : self.accel + 3] + self.rng.normal(0, ACCEL_SIGMA, 3)
        return [float(x), float(y), float(z), float(w)], g.tolist(), a.tolist()


class Lidar:
    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, site: str, seed: int = 2
    ) -> None:
        self.m, self.d = model, data
        self.site = model.site(site).id
        self.angles = np.linspace(-LIDAR_FOV / 2, LIDAR_FOV / 2, LIDAR_RAYS)
        self._local = np.stack(
            [np.cos(self.angles), np.sin(self.angles), np.zeros(LIDAR_RAYS)], axis=1
        )
        self._vec = np.zeros(LIDAR_RAYS * 3)
        self._dist = np.zeros(LIDAR_RAYS)
        self._geom = np.zeros(LIDAR_RAYS, dtype=np.int32)
        self._groups = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # the world only
        self.rng = np.random.default_rng(seed)

    def scan(self) -> np.ndarray:
        d = self.d
        R = d.site_xmat[self.site].reshape(3, 3)
        self._vec[:] = (self._local @ R.T).ravel()
        mujoco.mj_multiRay(
            self.m,
            d,
            d.site_xpos[self.site],
            self._vec,
            self._groups,
            1,
            -1,
            self._geom,
            self._dist,
            None,
            LIDAR_RAYS,
            RANGE_MAX,
        )
        r = self._dist + self.rng.normal(0, RANGE_SIGMA, LIDAR_RAYS)
        r[(self._geom < 0) | (self._dist < 0) | (r > RANGE_MAX)] = np.inf
        r[r < RANGE_MIN] = RANGE_MIN
        return r
