"""Odometry for the estimators: wheel odometry with the heading from the IMU's gyro.

Wheel odometry's heading drifts with the wheels' scale error and slip; the chassis
gyro's rate is far better. Between two odometry samples at t0 and t1 the fused pose
moves by the wheels' translation ``(dx, dy)`` (in the body frame at t0) and turns by
``integral_t0^t1 omega_z dt`` from the gyro (trapezoidal), or by the wheels' turn when no
gyro sample covers the interval. :meth:`at` interpolates the fused pose at a scan's stamp.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections import deque

from .se2 import Pose2, compose, relative, wrap


class FusedOdometry:
    def __init__(self, history: int = 200) -> None:
        self._wheel: Pose2 | None = None
        self._t = 0.0
        self.pose: Pose2 = (0.0, 0.0, 0.0)
        self._gyro: deque[tuple[float, float]] = deque(maxlen=400)
        self._hist: deque[tuple[float, Pose2]] = deque(maxlen=history)
        self._wheel_hist: deque[tuple[float, Pose2]] = deque(maxlen=history)

    @property
    def last_wheel(self) -> Pose2:
        return self._wheel if self._wheel is not None else (0.0, 0.0, 0.0)

    def gyro(self, t: float, wz: float) -> None:
        if math.isfinite(t) and math.isfinite(wz):
            self._gyro.append((t, wz))

    def _turn(self, t0: float, t1: float) -> float | None:
        pts = [(t, w) for t, w in self._gyro if t0 <= t <= t1]
        if len(pts) < 2 or pts[0][0] - t0 > 0.05 or t1 - pts[-1][0] > 0.05:
            return None
        # trapezoids between samples, the ends held flat
        s = pts[0][1] * (pts[0][0] - t0) + pts[-1][1] * (t1 - pts[-1][0])
        for (ta, wa), (tb, wb) in itertools.pairwise(pts):
            s += 0.5 * (wa + wb) * (tb - ta)
        return s

    def wheel(self, t: float, pose: Pose2) -> Pose2:
        """Take a wheel odometry sample; returns the fused pose at ``t``."""
        if self._wheel is None or t <= self._t:
            if self._wheel is None:
                self._hist.append((t, self.pose))
                self._wheel_hist.append((t, pose))
            self._wheel, self._t = pose, max(t, self._t)
            return self.pose
        d = relative(self._wheel, pose)
        turn = self._turn(self._t, t)
        self.pose = compose(self.pose, (d[0], d[1], d[2] if turn is None else wrap(turn)))
        self._wheel, self._t = pose, t
        self._hist.append((t, self.pose))
        self._wheel_hist.append((t, pose))
        return self.pose

    def at(self, t: float) -> Pose2 | None:
        """The fused pose at ``t``, interpolated; None before the first sample."""
        return _interpolate(self._hist, t)

    def wheel_at(self, t: float) -> Pose2 | None:
        """The wheel odometry's pose at ``t``, interpolated."""
        return _interpolate(self._wheel_hist, t)


def _interpolate(hist: deque[tuple[float, Pose2]], t: float) -> Pose2 | None:
    if not hist:
        return None
    times = [h[0] for h in hist]
    i = bisect.bisect_left(times, t)
    if i <= 0:
        return hist[0][1]
    if i >= len(times):
        return hist[-1][1]
    (ta, a), (tb, b) = hist[i - 1], hist[i]
    f = (t - ta) / (tb - ta) if tb > ta else 1.0
    d = relative(a, b)
    return compose(a, (f * d[0], f * d[1], f * d[2]))
