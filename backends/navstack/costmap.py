"""The navigation costmap: the loaded map and what the lidars see, inflated by the base.

Two layers on the loaded map's grid, as Nav2's costmap_2d has them: the **static** layer
(the map's occupied cells; unknown cells count as occupied, so a plan never leaves the
mapped floor) and the **obstacle** layer, a log-odds grid fed by both scans (each beam
lowers the cells it passes through and raises the cell it ends in, the inverse sensor
model of :mod:`.occupancy_grid`), so an obstacle the map does not have is marked when a
beam ends on it and cleared when beams pass where it was. Returns closer than
``static_tolerance`` to a static obstacle are the map's walls seen again (localization
is a few cm off) and are left to the static layer, so walls are never thickened. The
depth cameras' frames, where given (:meth:`Costmap.integrate_depth`), feed a 3D
**voxel layer** (:mod:`.voxel_layer`, Nav2's): what it marks between the floor and the
robot's height joins the obstacle layer, with the same tolerance.

The **inflation** is computed from the union of both: ``d``, the distance of a cell to
the nearest obstacle's face (scipy's exact Euclidean distance transform, through
:class:`~.distance_field.DistanceField`), gives

* lethal where ``d < robot_radius`` (the base's centre cannot be there),
* cost ``exp(-cost_scaling_factor (d - robot_radius))`` in (0, 1] out to
  ``inflation_radius``, 0 beyond (Nav2's inflation layer, scaled to [0, 1]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Final

import numpy as np
from numpy.typing import NDArray

from gateway.robot import description

from .distance_field import F64, DistanceField
from .map_store import FREE, GridMap
from .occupancy_grid import OccupancyGrid
from .scan import Scan
from .se2 import Pose2, transform
from .voxel_layer import VoxelLayer, VoxelParams

#: the base's outline (its box) and the arms' at home: the robot's description's
#: (gateway/robot/description.py), named here for the footprint's readers
BASE_HALF: Final = description.BASE_HALF
ARMS_BOX: Final = description.ARMS_BOX


@dataclass(frozen=True)
class CostmapParams:
    """Nav2's names where one exists (docs/navigation.md)."""

    #: the lethal radius around an obstacle, for the base's centre (m): the robot's half
    #: width (the arms', ARMS_BOX) and a margin (description.ROBOT_RADIUS)
    robot_radius: float = description.ROBOT_RADIUS
    inflation_radius: float = 0.8
    cost_scaling_factor: float = 5.0
    #: lidar returns beyond this mark nothing; their beams clear up to it (m)
    obstacle_max_range: float = 3.5
    #: returns closer than this to a static obstacle are that obstacle (m)
    static_tolerance: float = 0.15

    def __post_init__(self) -> None:
        if not 0.05 <= self.robot_radius <= 2.0:
            raise ValueError(f"robot_radius must be in [0.05, 2] m, got {self.robot_radius}")
        if not self.inflation_radius >= self.robot_radius:
            raise ValueError(
                f"inflation_radius ({self.inflation_radius}) must be >= robot_radius "
                f"({self.robot_radius})"
            )
        if not self.cost_scaling_factor > 0:
            raise ValueError(f"cost_scaling_factor must be > 0, got {self.cost_scaling_factor}")


class Costmap:
    """The layers on ``grid``'s cells (``[row, col]``, row 0 at the origin's y)."""

    def __init__(self, grid: GridMap, params: CostmapParams | None = None) -> None:
        if abs(grid.origin[2]) > 1e-9:
            raise ValueError("maps with a rotated origin are not supported")
        self.params = params or CostmapParams()
        self.resolution = grid.resolution
        self.origin = (float(grid.origin[0]), float(grid.origin[1]))
        self.shape = grid.cells.shape
        self.static = grid.cells != FREE
        self._static_df = DistanceField(self.static, self.resolution, self.origin, 1.0, True)
        h, w = self.shape
        self._seen = OccupancyGrid(self.resolution, max(2.0, max(h, w) * self.resolution))
        self._seen.origin = self.origin
        self.obstacles = np.zeros(self.shape, np.bool_)
        self._scan_marks = np.zeros(self.shape, np.bool_)
        #: the depth cameras' layer, made by the first frame
        self.voxels: VoxelLayer | None = None
        self.version = 0
        self._inflate()

    # --- layers -----------------------------------------------------------------------

    def integrate(self, pose: Pose2, scan: Scan) -> bool:
        """Add one scan seen from base ``pose`` (in ``map``) to the obstacle layer;
        True when the marked obstacles changed (the inflation is then redone)."""
        p = scan.points
        if len(p) == 0:
            return False
        o = np.asarray(scan.origin)
        r = np.hypot(p[:, 0] - o[0], p[:, 1] - o[1])
        near = r <= self.params.obstacle_max_range
        self._seen.integrate(pose, p[near], scan.origin)
        if not near.all():  # longer beams clear up to the range, and mark nothing
            far = p[~near]
            cut = o + (far - o) * (self.params.obstacle_max_range / r[~near])[:, None]
            self._seen.integrate(pose, cut, scan.origin, mark_ends=False)
        h, w = self.shape
        self._scan_marks = self._seen.occupied_mask()[:h, :w] & ~self._near_static
        return self._update_obstacles()

    def integrate_depth(
        self,
        origin: F64,
        points: F64,
        hit: NDArray[np.bool_] | None = None,
        params: VoxelParams | None = None,
    ) -> bool:
        """Add one depth camera frame (:meth:`.voxel_layer.VoxelLayer.integrate`: the
        camera's centre and its rays' points, in ``map``, 3D) to the obstacle layer;
        True when the marked obstacles changed (the inflation is then redone)."""
        if self.voxels is None:
            self.voxels = VoxelLayer(self.shape, self.resolution, self.origin, params)
        if not self.voxels.integrate(origin, points, hit):
            return False
        return self._update_obstacles()

    def _update_obstacles(self) -> bool:
        marked = self._scan_marks.copy()
        if self.voxels is not None:
            marked |= self.voxels.marked() & ~self._near_static
        if np.array_equal(marked, self.obstacles):
            return False
        self.obstacles = marked
        self._inflate()
        return True

    def clear_obstacles(self) -> None:
        self._seen.clear()
        self._scan_marks[:] = False
        if self.voxels is not None:
            self.voxels.clear()
        self.obstacles[:] = False
        self._inflate()

    def _inflate(self) -> None:
        if not hasattr(self, "_near_static"):
            self._near_static = self._static_df.dist < self.params.static_tolerance
        occ = self.static | self.obstacles
        df = DistanceField(occ, self.resolution, self.origin, self.params.inflation_radius, True)
        self.field = df
        d = df.dist
        pr = self.params
        self.lethal: NDArray[np.bool_] = d < pr.robot_radius
        cost = np.exp(-pr.cost_scaling_factor * (d - pr.robot_radius))
        cost[d >= pr.inflation_radius] = 0.0
        cost[self.lethal] = 1.0
        self.cost: F64 = cost
        self.version += 1

    # --- queries ----------------------------------------------------------------------

    def cell(self, x: float, y: float) -> tuple[int, int] | None:
        """(row, col) of a point, None outside the map (and for a point that is no
        number: an infinite or NaN coordinate, or one whose cell overflows)."""
        u = (x - self.origin[0]) / self.resolution
        v = (y - self.origin[1]) / self.resolution
        if not (math.isfinite(u) and math.isfinite(v)):
            return None
        c = math.floor((x - self.origin[0]) / self.resolution)
        r = math.floor((y - self.origin[1]) / self.resolution)
        h, w = self.shape
        return (r, c) if 0 <= r < h and 0 <= c < w else None

    def centre(self, rc: NDArray[np.intp]) -> F64:
        """Map coordinates (N, 2) of the centres of cells (N, 2) given as (row, col)."""
        res = self.resolution
        return np.stack(
            [self.origin[0] + (rc[:, 1] + 0.5) * res, self.origin[1] + (rc[:, 0] + 0.5) * res],
            1,
        )

    def clearance(self, pts: F64) -> F64:
        """Distance (m) of points (N, 2) to the nearest obstacle's face; negative inside
        one, and outside the map."""
        d, _ = self.field.lookup(pts)
        res = self.resolution
        h, w = self.shape
        u = (pts[:, 0] - self.origin[0]) / res
        v = (pts[:, 1] - self.origin[1]) / res
        out = (u < 0.5) | (v < 0.5) | (u >= w - 1.5) | (v >= h - 1.5)
        return np.where(out, -1.0, d)

    def footprint_clear(
        self, poses: F64, padding: float = 0.03, arms: bool = True
    ) -> NDArray[np.bool_]:
        """For poses (N, 3): whether the robot's outline (the base's box and, with
        ``arms``, the arms', each ``padding`` bigger) is clear of every obstacle."""
        outline = footprint(padding, self.resolution, arms)
        # the centre's clearance decides most poses at once: beyond the outline's
        # farthest point every heading is clear; within the base's half width an
        # obstacle is inside the outline (which the outline's points could miss)
        d0 = self.clearance(poses[:, :2])
        ok = d0 >= float(np.hypot(outline[:, 0], outline[:, 1]).max())
        check = np.flatnonzero(~ok & (d0 >= BASE_HALF[1] + padding))
        if len(check):
            p = poses[check]
            c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
            x = p[:, 0:1] + c[:, None] * outline[None, :, 0] - s[:, None] * outline[None, :, 1]
            y = p[:, 1:2] + s[:, None] * outline[None, :, 0] + c[:, None] * outline[None, :, 1]
            d = self.clearance(np.stack([x.ravel(), y.ravel()], 1)).reshape(x.shape)
            ok[check] = (d > 0.0).all(axis=1)
        return np.asarray(ok, np.bool_)

    def base_points(self, pose: Pose2, padding: float = 0.03) -> F64:
        """The outline's points in ``map`` at ``pose`` (for tests and drawings)."""
        return transform(pose, footprint(padding, self.resolution))


@lru_cache(maxsize=16)
def footprint(padding: float, step: float, arms: bool = True) -> F64:
    """Points (N, 2) in the base's frame, at most ``step`` apart, on the outlines of the
    base's box and (with ``arms``) the arms' (:data:`BASE_HALF`, :data:`ARMS_BOX`), each
    ``padding`` bigger: the robot's outline at home (the points inside the other box do
    no harm)."""
    hx, hy = BASE_HALF[0] + padding, BASE_HALF[1] + padding
    if not arms:
        base = _outline(-hx, hx, hy, step)
        base.flags.writeable = False  # shared: cached
        return base
    x0, x1, ay = ARMS_BOX
    out = np.concatenate(
        [
            _outline(-hx, hx, hy, step),
            _outline(x0 - padding, x1 + padding, ay + padding, step),
        ]
    )
    out.flags.writeable = False  # shared: cached
    return out


def _outline(x0: float, x1: float, hy: float, step: float) -> F64:
    nx, ny = max(2, math.ceil((x1 - x0) / step) + 1), max(2, math.ceil(2 * hy / step) + 1)
    xs, ys = np.linspace(x0, x1, nx), np.linspace(-hy, hy, ny)
    return np.concatenate(
        [
            np.stack([xs, np.full(nx, hy)], 1),
            np.stack([xs, np.full(nx, -hy)], 1),
            np.stack([np.full(ny, x1), ys], 1),
            np.stack([np.full(ny, x0), ys], 1),
        ]
    )
