"""The local controller: Regulated Pure Pursuit on the base's (vx, wz).

Nav2's RPP (Macenski et al., 2023): the carrot is the path's point ``L`` ahead of the
point nearest the base, ``L = clip(lookahead_time |v|, min_lookahead, max_lookahead)``
(the goal itself near the end); in the base frame at (x, y) its curvature is
``k = 2 y / L^2``, and the base runs at ``v`` along it, ``wz = v k``. The speed is
**regulated**: scaled down on tight curves (by ``r / regulated_linear_scaling_min_radius``
for a turning radius ``r`` below it), near obstacles (by the clearance over
``cost_scaling_dist``), and on the approach to the goal (by the distance over
``approach_velocity_scaling_dist``, not below ``min_approach_linear_velocity``). When the
carrot is more than ``rotate_to_heading_min_angle`` off the heading, the base turns in
place first; at the goal's position it turns in place to the goal's yaw. Commands are
ramped to ``max_linear_accel`` / ``max_angular_accel`` so the torso never shakes.

**Corners**: the planner's path is straight segments, with corners where it checked
that the robot's outline clears a turn on the spot (:mod:`.planner`); cutting a corner
on an arc is what put a hand into the doorway's frame. So a corner turning more than
``corner_min_angle`` is a stop: the carrot never passes it, the base slows down on the
approach as it does for the goal, and within ``corner_tolerance`` of it turns on the
spot until the carrot on the next segment is within ``align_tolerance`` of its heading,
then drives on.

Before a command goes out its arc is checked: the robot's outline (the base's box and
the arms' and hands', :data:`~.costmap.ARMS_BOX`), along the arc it would drive for
``max_allowed_time_to_collision`` (or its braking distance, whichever is longer), or
over the rest of a turn on the spot (at most 0.5 rad), must be clear on the costmap,
or :meth:`Controller.step` says ``blocked`` and stops (the navigator then replans or
recovers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .costmap import Costmap
from .distance_field import F64
from .se2 import Pose2, wrap

Outcome = Literal["driving", "rotating", "arrived", "blocked"]


@dataclass(frozen=True)
class ControllerParams:
    """Nav2 RPP's names (docs/navigation.md)."""

    desired_linear_vel: float = 0.6
    lookahead_time: float = 1.5
    min_lookahead_dist: float = 0.35
    max_lookahead_dist: float = 0.9
    rotate_to_heading_angular_vel: float = 0.8
    rotate_to_heading_min_angle: float = 0.6
    max_angular_vel: float = 0.8
    max_linear_accel: float = 0.4
    max_angular_accel: float = 1.0
    regulated_linear_scaling_min_radius: float = 0.9
    min_linear_vel: float = 0.08
    approach_velocity_scaling_dist: float = 0.4
    min_approach_linear_velocity: float = 0.06
    cost_scaling_dist: float = 0.2
    max_allowed_time_to_collision: float = 1.0
    xy_goal_tolerance: float = 0.04
    yaw_goal_tolerance: float = 0.04
    corner_min_angle: float = 0.15
    corner_tolerance: float = 0.05
    align_tolerance: float = 0.08
    #: a corner counts as reached once the base is level with it (along the segment)
    #: within this distance of it (m): beside it, off the line
    corner_reach: float = 0.25
    #: the outline's margin for the arc check while driving (m; turns: none)
    footprint_padding: float = 0.01

    def __post_init__(self) -> None:
        for name in ("desired_linear_vel", "lookahead_time", "min_lookahead_dist"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.max_lookahead_dist < self.min_lookahead_dist:
            raise ValueError("max_lookahead_dist must be >= min_lookahead_dist")


class Controller:
    """Follows one path at a time; :meth:`step` is called at the control rate."""

    def __init__(self, params: ControllerParams | None = None) -> None:
        self.params = params or ControllerParams()
        self.path: F64 = np.zeros((0, 2))
        self.goal_yaw = 0.0
        self.cmd = (0.0, 0.0)
        self._near = 0
        self._final_turn = False
        self._corners: list[int] = []
        self._align = False
        #: whether the turn to the goal's heading fits at the goal (None: not asked yet)
        self._goal_turn_fits: bool | None = None

    def set_path(self, path: F64, goal_yaw: float) -> None:
        self.path = np.asarray(path, np.float64)
        self.goal_yaw = goal_yaw
        self._near = 0
        self._align = True
        self._goal_turn_fits = None
        d = np.diff(self.path, axis=0)
        if len(d) > 1:
            h = np.arctan2(d[:, 1], d[:, 0])
            turn = np.abs(np.angle(np.exp(1j * np.diff(h))))
            self._corners = (np.flatnonzero(turn > self.params.corner_min_angle) + 1).tolist()
        else:
            self._corners = []

    def reset(self) -> None:
        self.cmd = (0.0, 0.0)
        self._final_turn = False

    def remaining(self, pose: Pose2) -> float:
        """Distance (m) along the path from the point nearest the base to the end."""
        p = self.path[self._near :]
        if len(p) == 0:
            return 0.0
        seg = np.hypot(*np.diff(p, axis=0).T).sum() if len(p) > 1 else 0.0
        return float(seg + math.hypot(p[0, 0] - pose[0], p[0, 1] - pose[1]))

    def step(self, pose: Pose2, dt: float, cm: Costmap) -> tuple[tuple[float, float], Outcome]:
        """The command (vx, wz) for the next ``dt`` seconds and what the base is doing."""
        pr = self.params
        x, y, yaw = pose
        goal = self.path[-1]
        dist_goal = math.hypot(goal[0] - x, goal[1] - y)
        # the goal's position: within half the tolerance, or within it once level with
        # the goal (the first point inside the circle is 3.5 cm off, which left no room
        # for localization's own centimetre or two by the ground truth); or at once
        # inside the circle where the turn to the goal's heading fits here and not at
        # the goal itself (a wall close ahead)
        if not self._final_turn and dist_goal < pr.xy_goal_tolerance:
            if self._goal_turn_fits is None:
                self._goal_turn_fits = self._turn_fits((goal[0], goal[1], yaw), cm)
            self._final_turn = (
                dist_goal < 0.5 * pr.xy_goal_tolerance
                or self._along(len(self.path) - 1, x, y) < 0.005
                or (not self._goal_turn_fits and self._turn_fits(pose, cm))
            )
        if self._final_turn:
            err = wrap(self.goal_yaw - yaw)
            if abs(err) < pr.yaw_goal_tolerance:
                self.cmd = self._ramp(0.0, 0.0, dt)
                done = abs(self.cmd[0]) < 1e-3 and abs(self.cmd[1]) < 1e-3
                return self.cmd, "arrived" if done else "rotating"
            return self._turn(err, dt, cm, pose)
        # the end of the segment: the next corner, or the goal
        end_i = self._corners[0] if self._corners else len(self.path) - 1
        d = np.hypot(self.path[:, 0] - x, self.path[:, 1] - y)
        if self._corners and (
            d[end_i] < pr.corner_tolerance
            or self._near >= end_i
            or (self._along(end_i, x, y) < pr.corner_tolerance and d[end_i] < pr.corner_reach)
        ):
            # the corner is reached (or the base is beside it: off the line, a few cm
            # wide of the corner's point, it would otherwise circle round the point):
            # turn to the next segment
            self._corners.pop(0)
            self._align = True
            self._near = end_i
            end_i = self._corners[0] if self._corners else len(self.path) - 1
        end = self.path[end_i]
        dist_end = float(d[end_i])
        along = self._along(end_i, x, y)
        # the carrot, never beyond the segment's end
        lo = self._near
        window = d[lo : min(lo + 40, end_i + 1)]
        self._near = lo + int(np.argmin(window))
        v_now = abs(self.cmd[0])
        look = float(
            np.clip(pr.lookahead_time * v_now, pr.min_lookahead_dist, pr.max_lookahead_dist)
        )
        ahead = np.flatnonzero(d[self._near : end_i + 1] >= look)
        if len(ahead):
            carrot = self.path[self._near + ahead[0]]
        else:
            # within the lookahead of the segment's end the carrot is a point on the
            # segment's line beyond its end, as Nav2 RPP's interpolate_curvature_after_goal:
            # aimed at the end itself, a base a few cm off the line had k = 2 y / L^2
            # grow without bound and spun on the spot beside the corner (under load,
            # where the ticks come late and the base is further off the line)
            carrot = end + self._direction(end_i) * max(look - max(along, 0.0), 0.0)
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = carrot[0] - x, carrot[1] - y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        angle = math.atan2(ly, lx)
        if self._align and (
            abs(angle) < pr.align_tolerance or dist_goal < 2 * pr.xy_goal_tolerance
        ):
            self._align = False
        turn_first = abs(angle) > pr.rotate_to_heading_min_angle or self._align
        if turn_first and dist_goal > 2 * pr.xy_goal_tolerance:
            if abs(self.cmd[0]) > 0.02:  # brake before turning on the spot: at twice
                # the ramp's rate, as for an obstacle (a new path may turn at once, and
                # every 0.1 m driven on may leave less room to turn)
                self.cmd = self._ramp(0.0, self.cmd[1], dt, brake=True)
                return self.cmd, "rotating"
            self._align = True
            return self._turn(angle, dt, cm, pose)
        l2 = max(lx * lx + ly * ly, 1e-6)
        k = 2.0 * ly / l2
        v = pr.desired_linear_vel
        if abs(k) > 1e-6 and 1.0 / abs(k) < pr.regulated_linear_scaling_min_radius:
            v *= max((1.0 / abs(k)) / pr.regulated_linear_scaling_min_radius, 0.2)
        clear = float(cm.clearance(np.array([[x, y]]))[0]) - cm.params.robot_radius
        if clear < pr.cost_scaling_dist:
            v *= max(clear / pr.cost_scaling_dist, 0.5)
        v = max(v, pr.min_linear_vel)
        left = max(along, 0.0)  # along the segment: beside its end is at its end
        if left < pr.approach_velocity_scaling_dist:  # the goal's, or a corner's
            v = min(
                v,
                max(
                    v * left / pr.approach_velocity_scaling_dist,
                    pr.min_approach_linear_velocity,
                ),
            )
        # and never faster than the ramp can stop from by the end (v^2 = 2 a d): from
        # full speed the 0.4 m of the approach scaling is too short a braking distance,
        # and the base ran 5-10 cm past the goal's 4 cm before it stood (issue 24)
        stop = math.sqrt(2.0 * pr.max_linear_accel * max(left - 0.5 * pr.xy_goal_tolerance, 0.0))
        v = min(v, max(stop, pr.min_approach_linear_velocity))
        if along < 0 and dist_end < pr.min_lookahead_dist:
            # past the goal (an overshoot): back onto it, steering on the goal itself
            v = -min(v, pr.min_approach_linear_velocity)
            ex, ey = end[0] - x, end[1] - y
            lx, ly = c * ex + s * ey, -s * ex + c * ey
            k = 2.0 * ly / max(lx * lx + ly * ly, 1e-6)
        w = float(np.clip(v * k, -pr.max_angular_vel, pr.max_angular_vel))
        if abs(v * k) > pr.max_angular_vel:
            v = w / k
        cmd = self._ramp(v, w, dt)
        if not self._arc_clear(pose, cmd, cm):
            self.cmd = self._ramp(0.0, 0.0, dt, brake=True)
            return self.cmd, "blocked"
        self.cmd = cmd
        return cmd, "driving"

    def _turn_fits(self, pose: Pose2, cm: Costmap) -> bool:
        """Whether the outline's sweep (no margin) from ``pose`` to the goal's heading,
        on the spot, is clear."""
        dh = wrap(self.goal_yaw - pose[2])
        n = max(2, math.ceil(abs(dh) / 0.05) + 1)
        th = pose[2] + dh * np.linspace(0.0, 1.0, n)
        poses = np.stack([np.full(n, pose[0]), np.full(n, pose[1]), th], 1)
        return bool(cm.footprint_clear(poses, padding=0.0).all())

    def _direction(self, i: int) -> F64:
        """The unit direction of the path at its point ``i`` (of the step into it)."""
        j = max(i, 1)
        seg = self.path[j] - self.path[j - 1] if len(self.path) > 1 else np.array([1.0, 0.0])
        n = float(np.hypot(*seg))
        return seg / n if n > 1e-9 else np.array([1.0, 0.0])

    def _along(self, i: int, x: float, y: float) -> float:
        """How far (m) the path's point ``i`` lies ahead of (x, y) along the path's
        direction there: negative once the base is past it."""
        u = self._direction(i)
        return float((self.path[i, 0] - x) * u[0] + (self.path[i, 1] - y) * u[1])

    def _turn(
        self, err: float, dt: float, cm: Costmap, pose: Pose2
    ) -> tuple[tuple[float, float], Outcome]:
        """Turn on the spot by ``err`` rad: ``rotating``, or ``blocked`` (and stop) where
        the outline's sweep over the rest of the turn is not clear."""
        pr = self.params
        # slow down towards the heading: w^2 <= 2 a |err|
        w_max = min(
            pr.rotate_to_heading_angular_vel, math.sqrt(2 * pr.max_angular_accel * 0.6 * abs(err))
        )
        w = math.copysign(max(w_max, 0.05), err)
        cmd = self._ramp(0.0, w, dt)
        if self._arc_clear(pose, cmd, cm, abs(err)):
            self.cmd = cmd
            return cmd, "rotating"
        self.cmd = self._ramp(0.0, 0.0, dt, True)
        return self.cmd, "blocked"

    def _ramp(self, v: float, w: float, dt: float, brake: bool = False) -> tuple[float, float]:
        pr = self.params
        k = 2.0 if brake else 1.0
        dv, dw = k * pr.max_linear_accel * dt, k * pr.max_angular_accel * dt
        v0, w0 = self.cmd
        return (v0 + float(np.clip(v - v0, -dv, dv)), w0 + float(np.clip(w - w0, -dw, dw)))

    def _arc_clear(
        self, pose: Pose2, cmd: tuple[float, float], cm: Costmap, turn: float = 0.5
    ) -> bool:
        """Whether the outline stays clear along the arc ``cmd`` drives (integrated in
        steps of half a cell), or for a turn on the spot over the next ``turn`` rad
        (at most 0.5)."""
        v, w = cmd
        pr = self.params
        if abs(v) < 1e-3:
            if abs(w) < 1e-3:
                return True
            span = min(0.5, turn + 0.02)
            th = pose[2] + math.copysign(1.0, w) * np.linspace(0.0, span, 11, dtype=np.float64)
            poses = np.stack([np.full(11, pose[0]), np.full(11, pose[1]), th], 1)
            return bool(cm.footprint_clear(poses, padding=0.0).all())
        brake = v * v / (2 * pr.max_linear_accel)
        length = max(abs(v) * pr.max_allowed_time_to_collision, brake + 0.05)
        n = max(2, math.ceil(length / (0.5 * cm.resolution)))
        dt = length / abs(v) / n
        # the heading turns for max_allowed_time_to_collision at most: at a creep (the
        # first ticks after a turn on the spot, the wz still ramping down) the braking
        # distance's 5 cm took seconds, swept the outline round by most of a radian
        # into the next wall, and a clear way read as blocked: stop, replan, turn again
        t = np.minimum(dt * np.arange(1, n + 1, dtype=np.float64), pr.max_allowed_time_to_collision)
        th = pose[2] + w * t
        xs = pose[0] + np.cumsum(v * dt * np.cos(th))
        ys = pose[1] + np.cumsum(v * dt * np.sin(th))
        # the whole outline, arms included: with the base's box alone a hand hit the
        # doorway's frame (issue 12)
        poses = np.stack([xs, ys, th], 1)
        return bool(cm.footprint_clear(poses, pr.footprint_padding).all())
