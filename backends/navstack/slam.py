"""2D SLAM from the two lidars and odometry: the map comes from the scans alone.

Per scan: predict the pose from odometry since the last scan, match the scan to the map
built so far (:class:`ScanMatcher` on the distance field of the occupied cells) and take
the matched pose. When the base has moved ``keyframe_distance`` or turned
``keyframe_angle`` since the last keyframe, the scan becomes a keyframe: it is drawn into
the log-odds grid and added to the :class:`PoseGraph` with the matched motion as its
constraint. Loop closures: a keyframe is matched (wider window) against the grid drawn
from old keyframes near it (closer than ``loop_radius`` but more than ``loop_min_travel``
of driving ago); a good match adds a constraint, the graph is optimised, and the grid is
redrawn from every keyframe at its corrected pose, so a wall seen twice is one wall.
Parameters follow slam_toolbox's names where one exists.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .distance_field import F64, DistanceField
from .map_store import GridMap
from .occupancy_grid import OccupancyGrid
from .pose_graph import PoseGraph
from .scan import Scan
from .scan_matcher import ScanMatcher
from .se2 import Pose2, compose, relative


@dataclass
class SlamParams:
    resolution: float = 0.05
    size: float = 40.0  # m, the square the map may grow in, centred on the start
    keyframe_distance: float = 0.2  # slam_toolbox: minimum_travel_distance
    keyframe_angle: float = 0.2  # slam_toolbox: minimum_travel_heading
    loop_radius: float = 1.5  # slam_toolbox: loop_search_maximum_distance
    loop_min_travel: float = 4.0  # m of driving between the two visits
    loop_min_score: float = 0.75
    loop_cooldown: float = 1.5  # m driven after a closure before the next try
    redraw_threshold: float = 0.01  # m: a closure that moves a keyframe more redraws
    match_min_score: float = 0.4  # below it, trust odometry for this scan
    odom_prior: tuple[float, float] = (0.03, 0.02)  # m, rad: the odometry's step, trusted so


@dataclass
class Keyframe:
    pose: Pose2
    scan: Scan
    travel: float  # m driven since mapping started


@dataclass
class SlamStats:
    scans: int = 0
    keyframes: int = 0
    loops: int = 0
    update_s: list[float] = field(default_factory=list)


class Slam:
    def __init__(self, params: SlamParams | None = None) -> None:
        self.p = params or SlamParams()
        self.grid = OccupancyGrid(self.p.resolution, self.p.size)
        self.graph = PoseGraph()
        self.matcher = ScanMatcher()
        self.loop_matcher = ScanMatcher(linear_window=0.4, angular_window=0.25, linear_step=0.05)
        self.keyframes: list[Keyframe] = []
        self.pose: Pose2 = (0.0, 0.0, 0.0)
        self._odom: Pose2 | None = None
        self._field: DistanceField | None = None
        self._travel = 0.0
        self._last_loop_travel = -1e9
        self._frames: set[str] = set()
        self.stats = SlamStats()
        self.version = 0  # counts changes of the grid

    def add(self, scan: Scan, odom: Pose2) -> Pose2:
        """Take one scan and the odometry pose at its stamp; returns the pose in ``map``."""
        t0 = time.perf_counter()
        if self._odom is None:
            self._odom = odom
            self._frames.add(scan.frame)
            self._keyframe(scan, None)
            return self.pose
        delta = relative(self._odom, odom)
        self._odom = odom
        self._travel += math.hypot(delta[0], delta[1])
        guess = compose(self.pose, delta)
        first = scan.frame not in self._frames  # each lidar's first scan: a keyframe as is
        self._frames.add(scan.frame)
        if first:
            self.pose = guess
            self._keyframe(scan, relative(self.keyframes[-1].pose, guess))
            return self.pose
        if self._field is not None and len(scan.points) >= 20:
            m = self.matcher.match(self._field, scan.points, guess, prior=self.p.odom_prior)
            self.pose = m.pose if m.score >= self.p.match_min_score else guess
        else:
            self.pose = guess
        last = self.keyframes[-1].pose
        moved = relative(last, self.pose)
        if (
            math.hypot(moved[0], moved[1]) >= self.p.keyframe_distance
            or abs(moved[2]) >= self.p.keyframe_angle
        ):
            self._keyframe(scan, moved)
        self.stats.scans += 1
        self.stats.update_s.append(time.perf_counter() - t0)
        return self.pose

    def odom_to_map(self) -> Pose2:
        """The map->odom transform: ``T_map_odom = T_map_base * T_odom_base^-1``."""
        if self._odom is None:
            return (0.0, 0.0, 0.0)
        return compose(self.pose, relative(self._odom, (0.0, 0.0, 0.0)))

    def _keyframe(self, scan: Scan, moved: Pose2 | None) -> None:
        i = self.graph.add_node(self.pose, moved)
        self.keyframes.append(Keyframe(self.pose, scan, self._travel))
        self.grid.integrate(self.pose, scan.points, scan.origin)
        self.stats.keyframes += 1
        if self._close_loop(i):
            poses = self.graph.optimize()
            shift = max(
                math.dist(kf.pose[:2], p[:2]) for kf, p in zip(self.keyframes, poses, strict=True)
            )
            for kf, p in zip(self.keyframes, poses, strict=True):
                kf.pose = p
            self.pose = poses[-1]
            if shift > self.p.redraw_threshold:
                self.redraw()
        self._field = self._make_field(self.grid.occupied_mask())
        self.version += 1

    def _make_field(self, occupied: np.ndarray) -> DistanceField:
        """The distance field of the occupied cells' bounding box and 1 m around it
        (the transform's cost grows with the area, and beyond it nothing is near)."""
        res = self.grid.resolution
        rows = np.flatnonzero(occupied.any(axis=1))
        cols = np.flatnonzero(occupied.any(axis=0))
        if len(rows) == 0:
            return DistanceField(occupied[:2, :2], res, self.grid.origin, max_distance=0.5)
        m = int(1.0 / res)
        r0, r1 = max(rows[0] - m, 0), min(rows[-1] + m + 1, occupied.shape[0])
        c0, c1 = max(cols[0] - m, 0), min(cols[-1] + m + 1, occupied.shape[1])
        origin = (self.grid.origin[0] + c0 * res, self.grid.origin[1] + r0 * res)
        return DistanceField(occupied[r0:r1, c0:c1], res, origin, max_distance=0.5)

    def _close_loop(self, i: int) -> bool:
        kf = self.keyframes[i]
        if kf.travel - self._last_loop_travel < self.p.loop_cooldown:
            return False
        old = [
            j
            for j, k in enumerate(self.keyframes[:i])
            if kf.travel - k.travel > self.p.loop_min_travel
            and math.dist(kf.pose[:2], k.pose[:2]) < self.p.loop_radius
        ]
        if len(old) < 3:
            return False
        # a local map from the old keyframes only
        local = OccupancyGrid(self.grid.resolution, self.p.size)
        for j in old:
            k = self.keyframes[j]
            local.integrate(k.pose, k.scan.points, k.scan.origin)
        fld = self._make_field(local.occupied_mask())
        m = self.loop_matcher.match(fld, kf.scan.points, kf.pose)
        if m.score < self.p.loop_min_score:
            return False
        anchor = min(old, key=lambda j: math.dist(self.keyframes[j].pose[:2], m.pose[:2]))
        rel = relative(self.keyframes[anchor].pose, m.pose)
        self.graph.add_loop(anchor, i, rel)
        self._last_loop_travel = kf.travel
        self.stats.loops += 1
        return True

    def redraw(self) -> None:
        self.grid.clear()
        for k in self.keyframes:
            self.grid.integrate(k.pose, k.scan.points, k.scan.origin)
        self.version += 1

    def to_map(self) -> GridMap:
        return self.grid.to_map()

    def occupied_points(self) -> F64:
        """Centres of the occupied cells, in ``map`` (for checks)."""
        r, c = np.nonzero(self.grid.occupied_mask())
        res = self.grid.resolution
        return np.stack(
            [self.grid.origin[0] + (c + 0.5) * res, self.grid.origin[1] + (r + 0.5) * res], 1
        )
