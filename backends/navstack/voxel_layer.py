"""The depth cameras' obstacle layer: a 3D voxel grid marked and cleared by ray tracing.

It follows Nav2's **voxel layer** (``nav2_costmap_2d::VoxelLayer``), not the
spatio-temporal voxel layer: a dense grid of ``z_voxels`` levels of ``z_resolution`` m
above each cell of the costmap, from the floor up; each depth point between
``min_obstacle_height`` and ``max_obstacle_height`` (the robot's height) within
``obstacle_max_range`` of the camera marks its voxel; each ray clears, in 3D, the voxels
it passes through from the camera up to its point (or up to ``raytrace_max_range``
where the pixel saw nothing), as Nav2's ``raytraceFreespace`` does; a cell of the
costmap is an obstacle when at least ``mark_threshold + 1`` voxels of its column are
marked (Nav2's ``mark_threshold``, 0 by default). The spatio-temporal layer's decay
(voxels forgotten after a time) suits a sensor that sweeps a crowd; here what the
cameras stop seeing stays until a ray passes through it, as in Nav2's voxel layer.

Clearing in 3D is the point: a table top at 0.71-0.75 m seen from 2 m away leaves the
cameras' view as the robot comes close, and the rays that then pass *under* it (to the
floor beyond) cross the columns of its cells but not its voxels, so it stays marked; a
2D layer's clearing would erase it. A box that is taken away is cleared by the rays
that now pass where it stood.

Everything is numpy, vectorised over the rays: one frame of a 64 x 48 ray grid (the
depth image subsampled: the layer needs 5 cm cells, not 640 x 480 pixels) costs about
12 ms of CPU (docs/performance.md). Not done yet (issue 24 item 1, the dynamic part):
the depth frames' way into the estimators' process while navigation runs; the layer
and its use by the costmap are tested with depth images MuJoCo ray-casts in the room
(tests/test_voxel_layer.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class VoxelParams:
    """Nav2's voxel layer's names (docs/navigation.md)."""

    z_resolution: float = 0.1  # m per level
    #: levels from the floor up; with 0.1 m, 1.8 m (the robot's 1.73 m at home)
    z_voxels: int = 18
    #: points below this are the floor (depth noise, the floor seen at a slant)
    min_obstacle_height: float = 0.05
    #: points above this cannot touch the robot: the robot's height
    max_obstacle_height: float = 1.8
    obstacle_max_range: float = 3.5  # m from the camera: farther points mark nothing
    raytrace_max_range: float = 4.0  # m: how far a ray clears (a pixel without return too)
    mark_threshold: int = 0  # a column with more marked voxels than this is an obstacle

    def __post_init__(self) -> None:
        if not 0.01 <= self.z_resolution <= 1.0:
            raise ValueError(f"z_resolution must be in [0.01, 1] m, got {self.z_resolution}")
        if not 1 <= self.z_voxels <= 256:
            raise ValueError(f"z_voxels must be in [1, 256], got {self.z_voxels}")
        if not 0.0 <= self.min_obstacle_height < self.max_obstacle_height:
            raise ValueError(
                "need 0 <= min_obstacle_height < max_obstacle_height, got "
                f"{self.min_obstacle_height} and {self.max_obstacle_height}"
            )
        if not 0.0 < self.obstacle_max_range <= self.raytrace_max_range:
            raise ValueError(
                "need 0 < obstacle_max_range <= raytrace_max_range, got "
                f"{self.obstacle_max_range} and {self.raytrace_max_range}"
            )
        if not 0 <= self.mark_threshold < self.z_voxels:
            raise ValueError(f"mark_threshold must be in [0, z_voxels), got {self.mark_threshold}")


class VoxelLayer:
    """Voxels ``[level, row, col]`` over a costmap's grid of ``shape`` cells of
    ``resolution`` m, the grid's cell (0, 0) at ``origin`` (x, y) in ``map``."""

    def __init__(
        self,
        shape: tuple[int, int],
        resolution: float,
        origin: tuple[float, float],
        params: VoxelParams | None = None,
    ) -> None:
        h, w = shape
        if h <= 0 or w <= 0:
            raise ValueError(f"shape must be positive, got {shape}")
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be a positive number of m, got {resolution}")
        self.params = params or VoxelParams()
        self.shape = (h, w)
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.voxels = np.zeros((self.params.z_voxels, h, w), np.bool_)

    def clear(self) -> None:
        self.voxels[:] = False

    def marked(self) -> NDArray[np.bool_]:
        """The costmap's obstacle cells (rows, cols): columns with more than
        ``mark_threshold`` marked voxels."""
        out: NDArray[np.bool_] = self.voxels.sum(axis=0) > self.params.mark_threshold
        return out

    def _index(
        self, pts: F64
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
        """(level, row, col) of points (N, 3), and whether each is inside the grid."""
        res, pr = self.resolution, self.params
        c = np.floor((pts[:, 0] - self.origin[0]) / res).astype(np.intp)
        r = np.floor((pts[:, 1] - self.origin[1]) / res).astype(np.intp)
        k = np.floor(pts[:, 2] / pr.z_resolution).astype(np.intp)
        h, w = self.shape
        inside = (c >= 0) & (c < w) & (r >= 0) & (r < h) & (k >= 0) & (k < pr.z_voxels)
        return k, r, c, inside

    def integrate(self, origin: F64, points: F64, hit: NDArray[np.bool_] | None = None) -> bool:
        """One depth frame: ``origin`` (3,) the camera's optical centre in ``map``,
        ``points`` (N, 3) in ``map`` where each ray ended (its depth point; where
        ``hit`` is False the pixel saw nothing and the point is only the ray's
        direction, cleared up to ``raytrace_max_range``). Clears along every ray, then
        marks; True when the marked cells changed."""
        pr = self.params
        o = np.asarray(origin, np.float64).reshape(3)
        p = np.asarray(points, np.float64).reshape(-1, 3)
        if len(p) == 0:
            return False
        hit = np.ones(len(p), np.bool_) if hit is None else np.asarray(hit, np.bool_)
        d = p - o
        rng = np.linalg.norm(d, axis=1)
        ok = rng > 1e-6
        d, rng, p, hit = d[ok], rng[ok], p[ok], hit[ok]
        u = d / rng[:, None]
        before = self.marked()
        # clearing: the voxels from the camera up to half a step short of the point (its
        # own voxel is the point's to mark), or to the raytrace range
        reach = np.where(hit, np.minimum(rng, pr.raytrace_max_range), pr.raytrace_max_range)
        step = 0.5 * min(self.resolution, pr.z_resolution)
        n = max(1, math.ceil(float(reach.max()) / step))
        t = np.arange(n, dtype=np.float64) * step
        along = t[None, :] < (reach - step)[:, None]  # (rays, samples)
        ri, si = np.nonzero(along)
        samples = o[None] + u[ri] * t[si, None]
        k, r, c, inside = self._index(samples)
        self.voxels[k[inside], r[inside], c[inside]] = False
        # marking: the points between the floor and the robot's height, in range
        z = p[:, 2]
        mark = hit & (rng <= pr.obstacle_max_range)
        mark &= (z >= pr.min_obstacle_height) & (z <= pr.max_obstacle_height)
        k, r, c, inside = self._index(p[mark])
        self.voxels[k[inside], r[inside], c[inside]] = True
        return not np.array_equal(before, self.marked())


def depth_rays(
    depth: F64, fx: float, fy: float, cx: float, cy: float, stride: int = 10
) -> tuple[F64, NDArray[np.bool_]]:
    """The rays of a depth image (H, W) in m along the optical axis (0: no return), one
    every ``stride`` pixels each way: points (N, 3) in the optical frame (z forward, x
    right, y down), and which of them are returns (for the others, the point at depth 1
    along the pixel's ray: its direction)."""
    if depth.ndim != 2:
        raise ValueError(f"depth must be an (H, W) image, got shape {depth.shape}")
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    v, u = np.mgrid[0 : depth.shape[0] : stride, 0 : depth.shape[1] : stride]
    z = depth[v, u].astype(np.float64).ravel()
    hit = np.isfinite(z) & (z > 0)
    zz = np.where(hit, z, 1.0)
    x = (u.ravel() - cx) / fx * zz
    y = (v.ravel() - cy) / fy * zz
    return np.stack([x, y, zz], 1), hit
