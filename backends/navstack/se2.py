"""Planar rigid transforms, as (x, y, theta) triples.

A pose ``a = (x, y, theta)`` maps a point p of its own frame into the parent frame:
``a * p = R(theta) p + (x, y)``. Composition ``a * b`` is the pose of b's frame in a's
parent, ``(x_a + R(theta_a) t_b, theta_a + theta_b)``; the inverse is
``(-R(theta)^T t, -theta)``; ``relative(a, b) = a^-1 * b`` is b seen from a.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Pose2 = tuple[float, float, float]
F64 = NDArray[np.float64]


def wrap(a: float) -> float:
    """The angle ``a`` in [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def compose(a: Pose2, b: Pose2) -> Pose2:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2]))


def inverse(a: Pose2) -> Pose2:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap(-a[2]))


def relative(a: Pose2, b: Pose2) -> Pose2:
    """``a^-1 * b``: the pose of b in a's frame."""
    return compose(inverse(a), b)


def transform(pose: Pose2, pts: F64) -> F64:
    """Points (N, 2) of ``pose``'s frame in its parent frame."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    out = np.empty_like(pts)
    out[:, 0] = c * pts[:, 0] - s * pts[:, 1] + pose[0]
    out[:, 1] = s * pts[:, 0] + c * pts[:, 1] + pose[1]
    return out


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The rotation about z of a quaternion (ROS order), for planar poses."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
