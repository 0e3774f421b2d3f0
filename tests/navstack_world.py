"""A synthetic world for the navigation stack's unit tests: boxes on a plane, lidar
scans ray-cast on them exactly (slab method, numpy), odometry with a scale error."""

from __future__ import annotations

import itertools
import math

import numpy as np

from backends.navstack.map_store import FREE, OCCUPIED, GridMap
from backends.navstack.scan import MOUNTS, Scan
from backends.navstack.se2 import Pose2, compose, transform

#: (centre x, centre y, half x, half y): two rooms joined by a 1 m doorway, a box, a pillar
BOXES = (
    (5.0, 0.0, 0.05, 3.05),
    (-3.0, 0.0, 0.05, 3.05),
    (1.0, 3.0, 4.05, 0.05),
    (1.0, -3.0, 4.05, 0.05),
    (3.0, 1.75, 0.05, 1.25),
    (3.0, -1.75, 0.05, 1.25),
    (1.8, 1.6, 0.05, 0.05),
    (4.5, -2.2, 0.25, 0.6),
    (-2.85, -2.0, 0.1, 0.25),
    (-1.0, 1.5, 0.3, 0.2),
)
FOV = math.radians(270.0)
RAYS = 541
RANGE_MAX = 12.0


def cast(origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Distances from ``origin`` along unit ``dirs`` (N, 2) to the first box."""
    b = np.array(BOXES)
    lo, hi = b[:, :2] - b[:, 2:], b[:, :2] + b[:, 2:]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs  # (N, 2)
        t1 = (lo[None] - origin[None, None]) * inv[:, None]
        t2 = (hi[None] - origin[None, None]) * inv[:, None]
    tmin = np.nanmax(np.minimum(t1, t2), axis=2)
    tmax = np.nanmin(np.maximum(t1, t2), axis=2)
    hit = tmax >= np.maximum(tmin, 0.0)
    t = np.where(hit, np.maximum(tmin, 0.0), np.inf)
    return t.min(axis=1)


def scan_at(
    pose: Pose2,
    frame: str,
    stamp: float = 0.0,
    sigma: float = 0.01,
    rng: np.random.Generator | None = None,
) -> Scan:
    rng = rng or np.random.default_rng(0)
    mount = MOUNTS[frame]
    sensor = compose(pose, mount)
    a = -FOV / 2 + np.arange(RAYS) * FOV / (RAYS - 1)
    dirs = np.stack([np.cos(a + sensor[2]), np.sin(a + sensor[2])], 1)
    r = cast(np.array(sensor[:2]), dirs) + rng.normal(0, sigma, RAYS)
    r[r > RANGE_MAX] = np.inf
    return Scan.from_ranges(stamp, frame, r, -FOV / 2, FOV / (RAYS - 1), 0.05, RANGE_MAX)


def reference_map(resolution: float = 0.05) -> GridMap:
    """The boxes rasterized: a cell is occupied where a box covers its centre."""
    x0, y0, x1, y1 = -3.5, -3.5, 5.5, 3.5
    w, h = round((x1 - x0) / resolution), round((y1 - y0) / resolution)
    cx = x0 + (np.arange(w) + 0.5) * resolution
    cy = y0 + (np.arange(h) + 0.5) * resolution
    X, Y = np.meshgrid(cx, cy)
    cells = np.full((h, w), FREE, np.int8)
    for bx, by, hx, hy in BOXES:
        cells[(np.abs(X - bx) <= hx) & (np.abs(Y - by) <= hy)] = OCCUPIED
    return GridMap(cells, resolution, (x0, y0, 0.0))


def occupied_points(grid: GridMap) -> np.ndarray:
    r, c = np.nonzero(grid.cells == OCCUPIED)
    return np.stack(
        [
            grid.origin[0] + (c + 0.5) * grid.resolution,
            grid.origin[1] + (r + 0.5) * grid.resolution,
        ],
        1,
    )


def surface_points(grid: GridMap) -> np.ndarray:
    """Centres of the occupied cells that face the rooms' free space (what a lidar
    inside can see, occlusions aside)."""
    from scipy import ndimage

    free = grid.cells == FREE
    x = grid.origin[0] + (np.arange(grid.width) + 0.5) * grid.resolution
    y = grid.origin[1] + (np.arange(grid.height) + 0.5) * grid.resolution
    X, Y = np.meshgrid(x, y)
    free &= (np.abs(X - 1.0) < 3.95) & (np.abs(Y) < 2.95)
    face = (grid.cells == OCCUPIED) & ndimage.binary_dilation(free)
    r, c = np.nonzero(face)
    return np.stack([x[c], y[r]], 1)


def loop_path(step: float = 0.05) -> list[Pose2]:
    """A loop through both rooms and the doorway and back, poses every ``step`` m."""
    way = [
        (0.0, 0.0),
        (1.5, -1.0),
        (2.2, 0.0),
        (3.8, 0.0),
        (4.0, 1.8),
        (3.8, 0.0),
        (2.2, 0.0),
        (0.5, 1.8),
        (-2.0, 0.5),
        (-2.0, -1.5),
        (0.0, -1.5),
        (0.0, 0.0),
    ]
    out: list[Pose2] = []
    for (ax, ay), (bx, by) in itertools.pairwise(way):
        yaw = math.atan2(by - ay, bx - ax)
        n = max(1, int(math.hypot(bx - ax, by - ay) / step))
        if out:  # turn in place towards the next leg
            y0 = out[-1][2]
            dy = (yaw - y0 + math.pi) % (2 * math.pi) - math.pi
            for k in range(1, int(abs(dy) / 0.1) + 1):
                out.append((ax, ay, y0 + math.copysign(0.1 * k, dy)))
        for k in range(n):
            f = k / n
            out.append((ax + f * (bx - ax), ay + f * (by - ay), yaw))
    return out


class DriftingOdometry:
    """Odometry that integrates the true motion with a 1 % scale error and a small
    yaw drift, as wheel odometry does."""

    def __init__(self, start: Pose2, scale: float = 1.01, yaw_drift: float = 0.01) -> None:
        self.true = start
        self.odom: Pose2 = (0.0, 0.0, 0.0)
        self.scale = scale
        self.yaw_drift = yaw_drift

    def move_to(self, pose: Pose2) -> Pose2:
        from backends.navstack.se2 import relative

        d = relative(self.true, pose)
        self.true = pose
        step = (d[0] * self.scale, d[1] * self.scale, d[2] * (1 + self.yaw_drift))
        self.odom = compose(self.odom, step)
        return self.odom


def to_world(pose: Pose2, pts: np.ndarray) -> np.ndarray:
    return transform(pose, pts)
