"""Laser scans as points in the base frame.

The two lidars sit on the base (docs/frames.md; their mounts are the robot's
description's, ``gateway.robot.description.LIDARS``): ``laser_forward_link`` on the
front face looking forward and ``laser_back_link`` on the back face turned by pi. A beam i of a
sensor_msgs/LaserScan has the angle ``angle_min + i * angle_increment`` in the sensor
frame; ranges outside [range_min, range_max) or not finite are no return (REP 117).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from gateway.robot.description import LIDARS

from .se2 import Pose2, transform

MOUNTS: Final[dict[str, Pose2]] = dict(LIDARS)


@dataclass(frozen=True)
class Scan:
    """One scan's returns: ``points`` (N, 2) in ``base_footprint`` and the sensor's
    ``origin`` there; ``stamp`` in seconds."""

    stamp: float
    frame: str
    points: NDArray[np.float64]
    origin: tuple[float, float]

    @staticmethod
    def from_ranges(
        stamp: float,
        frame: str,
        ranges: NDArray[np.float64],
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
    ) -> Scan:
        mount = MOUNTS.get(frame)
        if mount is None:
            raise ValueError(f"unknown lidar frame {frame!r} (known: {', '.join(MOUNTS)})")
        r = np.asarray(ranges, np.float64)
        a = angle_min + angle_increment * np.arange(r.size)
        ok = np.isfinite(r) & (r >= range_min) & (r < range_max)
        local = np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1)
        return Scan(stamp, frame, transform(mount, local), (mount[0], mount[1]))

    def subsample(self, n: int) -> NDArray[np.float64]:
        """About ``n`` points, evenly spread over the scan."""
        if len(self.points) <= n:
            return self.points
        idx = np.linspace(0, len(self.points) - 1, n).round().astype(np.intp)
        return self.points[idx]
