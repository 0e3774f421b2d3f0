"""The estimators behind mapping_node and localization_node, fed by the robot's topics.

One :class:`Engine` does one thing at a time: nothing, localization (a
:class:`ParticleFilter` on a loaded map) or mapping (a :class:`Slam` run). It takes
odometry, gyro rates and scans in stamp order and keeps ``estimate``: the base's pose in
``map``, its covariance and the map->odom transform ``T_map_odom = T_map_base
T_odom_base^-1`` at the stamp of the last scan. It is single-threaded: the stack runs it
in a process of its own (:mod:`.worker`), or inline in tests.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .distance_field import F64
from .localization_health import HealthParams, LocalizationHealth
from .map_store import GridMap
from .odometry import FusedOdometry
from .particle_filter import FilterParams, ParticleFilter
from .scan import Scan
from .se2 import Pose2, compose, inverse
from .slam import Slam, SlamParams

State = Literal["idle", "localizing", "mapping"]
#: Scans judged after a (re)localization even while the base stands still: the filter
#: weighs a scan only once the base has moved (as AMCL does), and a wrong pose given at
#: rest would go unjudged until the robot drove on it. Judged, not weighed: the same
#: scan weighed ten times over is not ten observations, and made the filter sure of a
#: pose 0.2 m off
JUDGED_SCANS = 10


@dataclass
class Estimate:
    stamp: float
    pose: Pose2  # base_footprint in map
    covariance: F64  # 3x3, x y theta
    map_odom: Pose2  # odom in map


@dataclass
class EngineStats:
    update_s: list[float] = field(default_factory=list)


class Engine:
    def __init__(
        self, filter_params: FilterParams | None = None, health: HealthParams | None = None
    ) -> None:
        self.state: State = "idle"
        self.odom = FusedOdometry()
        self.filter: ParticleFilter | None = None
        self.slam: Slam | None = None
        self.filter_params = filter_params or FilterParams()
        self.estimate: Estimate | None = None
        self.stats = EngineStats()
        self.map_version = 0
        self.health = LocalizationHealth(health)
        self._judge = 0  # scans still to judge standing still (see JUDGED_SCANS)

    # --- commands ---------------------------------------------------------------------

    def localize(self, grid: GridMap, pose: Pose2, covariance: F64) -> None:
        self.slam = None
        self.filter = ParticleFilter(grid, self.filter_params)
        self.filter.initialize(pose, covariance)
        self.state = "localizing"
        self.health.restart(self._last_t())
        self._judge = JUDGED_SCANS
        self._set_estimate(self.odom.last_wheel, self._last_t(), pose, np.asarray(covariance))

    def relocalize(self, pose: Pose2, covariance: F64) -> None:
        if self.filter is None:
            raise RuntimeError("localization is not running")
        self.filter.initialize(pose, covariance)
        self.health.restart(self._last_t())
        self._judge = JUDGED_SCANS
        self._set_estimate(self.odom.last_wheel, self._last_t(), pose, np.asarray(covariance))

    def start_mapping(self, params: SlamParams | None = None) -> None:
        self.filter = None
        self.slam = Slam(params)
        self.state = "mapping"
        self.estimate = None

    def finish_mapping(self) -> GridMap:
        if self.slam is None:
            raise RuntimeError("mapping is not running")
        if self.slam.keyframes:
            self.slam.redraw()
        grid = self.slam.to_map()
        return grid

    def stop(self) -> None:
        self.filter = None
        self.slam = None
        self.state = "idle"
        self.estimate = None

    # --- inputs -----------------------------------------------------------------------

    def _last_t(self) -> float:
        return self.estimate.stamp if self.estimate else 0.0

    def on_odom(self, t: float, pose: Pose2) -> None:
        self.odom.wheel(t, pose)
        self.health.on_odom(t)

    def on_gyro(self, t: float, wz: float) -> None:
        self.odom.gyro(t, wz)

    def on_scan(self, scan: Scan) -> Estimate | None:
        odom = self.odom.at(scan.stamp)
        wheel = self.odom.wheel_at(scan.stamp)
        if odom is None or self.state == "idle":
            return None
        t0 = time.perf_counter()
        if self.filter is not None:
            self.filter.predict(odom)
            match_d = self.health.p.match_d
            if self.filter.update(scan.points, match_d=match_d):
                self.health.on_scan(scan.stamp, self.filter.match)
            elif self._judge > 0:
                self._judge -= 1
                self.health.on_scan(scan.stamp, self.filter.match_of(scan.points, match_d))
            else:
                self.health.on_scan(scan.stamp, None)
            pose, cov = self.filter.estimate()
        elif self.slam is not None:
            pose = self.slam.add(scan, odom)
            cov = np.diag([1e-4, 1e-4, 1e-4])
            self.map_version = self.slam.version
        else:
            return None
        self.stats.update_s.append(time.perf_counter() - t0)
        return self._set_estimate(wheel or odom, scan.stamp, pose, cov)

    def _set_estimate(self, wheel: Pose2, t: float, pose: Pose2, cov: F64) -> Estimate:
        """``map_odom`` relates ``map`` to the wheel odometry's frame, the one
        ``/feedback/odom`` is in (the gyro's heading is the estimators' own)."""
        self.estimate = Estimate(t, pose, cov, compose(pose, inverse(wheel)))
        return self.estimate

    def update_times(self) -> list[float]:
        """Seconds per filter or SLAM update so far (for benchmarks)."""
        return list(self.stats.update_s)

    def current_map(self) -> GridMap | None:
        """The map being built (None when not mapping or nothing seen yet)."""
        if self.slam is None or not self.slam.keyframes:
            return None
        return self.slam.to_map()


def covariance3(cov6: list[float]) -> F64:
    """The (x, y, yaw) block of a ROS 6x6 row-major covariance."""
    c = np.asarray(cov6, np.float64).reshape(6, 6)
    idx = [0, 1, 5]
    return c[np.ix_(idx, idx)]


def covariance6(cov3: F64) -> list[float]:
    c = np.zeros((6, 6))
    idx = [0, 1, 5]
    c[np.ix_(idx, idx)] = cov3
    return [float(v) for v in c.ravel()]


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
