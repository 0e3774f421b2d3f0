"""One navigation goal's life: plan, follow, replan when blocked, recover, end.

A small version of Nav2's default behaviour tree (``navigate_to_pose``): plan with the
:class:`~.planner.GlobalPlanner`, follow with the :class:`~.controller.Controller`;
when the obstacle layer changes and the path ahead (``blocked_lookahead`` m) crosses a
lethal cell, or the controller's arc check says ``blocked``, replan at once; when no
plan helps, run the :class:`~.recoveries.Recoveries` (stop and wait, back up) and
replan after each; the goal fails when they are used up, or when the base made less
than ``progress_dist`` of progress in ``progress_timeout`` s (Nav2's progress checker:
progress is moving that far from where the base was at the last progress, or coming
that much closer to the goal along the path; a replan lengthens the path, so the
distance along it alone would take a detour for no progress).
:meth:`NavTask.tick` is called at the control rate with the base's pose in ``map``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .controller import Controller
from .costmap import Costmap
from .distance_field import F64
from .planner import GlobalPlanner, PlanError
from .recoveries import BackUp, Recoveries, Wait
from .se2 import Pose2, wrap


@dataclass(frozen=True)
class TaskParams:
    blocked_lookahead: float = 2.5
    progress_dist: float = 0.2
    progress_timeout: float = 15.0
    #: replan this long after a plan at most while the arc stays blocked (s)
    blocked_patience: float = 1.0
    #: how far the base may drive straight out to where it can turn (m)
    leave_max: float = 1.0


@dataclass
class Tick:
    cmd: tuple[float, float]
    state: str  # planning, driving, recovering, reached, failed
    distance: float
    reason: str = ""
    path: F64 | None = field(default=None)  # a new path, when it changed


class NavTask:
    def __init__(
        self,
        goal_id: int,
        goal: Pose2,
        costmap: Costmap,
        planner: GlobalPlanner | None = None,
        controller: Controller | None = None,
        recoveries: Recoveries | None = None,
        params: TaskParams | None = None,
    ) -> None:
        self.goal_id = goal_id
        self.goal = goal
        self.cm = costmap
        self.planner = planner or GlobalPlanner()
        self.ctl = controller or Controller()
        self.rec = recoveries or Recoveries()
        self.params = params or TaskParams()
        self.state = "planning"
        self.path: F64 = np.zeros((0, 2))
        self.behaviour: Wait | BackUp | None = None
        self._blocked_since: float | None = None
        # (t, distance remaining, x, y) at the last progress
        self._progress = (0.0, math.inf, 0.0, 0.0)
        self.reason = ""
        self._pose: Pose2 | None = None  # at the newest tick

    def plan(self, pose: Pose2, t: float = 0.0) -> F64:
        """The first plan (raises :class:`PlanError`); the task then drives."""
        self._set_path(self._plan_from(pose))
        self.state = "driving"
        self._progress = (t, self.ctl.remaining(pose), pose[0], pose[1])
        return self.path

    def _set_path(self, path: F64) -> None:
        self.path = path
        self.ctl.set_path(path, self.goal[2])

    def _path_blocked(self) -> bool:
        p = self.path[self.ctl._near :]
        if len(p) == 0:
            return False
        n = min(len(p), math.ceil(self.params.blocked_lookahead / 0.05))
        c = np.floor((p[:n] - np.asarray(self.cm.origin)) / self.cm.resolution).astype(np.intp)
        h, w = self.cm.shape
        c[:, 0] = np.clip(c[:, 0], 0, w - 1)
        c[:, 1] = np.clip(c[:, 1], 0, h - 1)
        lethal = self.cm.lethal[c[:, 1], c[:, 0]]
        # the first cells may be lethal when the base stands close to something
        return bool(lethal[3:].any())

    def _replan(self, pose: Pose2) -> F64 | None:
        try:
            path = self._plan_from(pose)
        except PlanError as e:
            self.reason = str(e)
            return None
        self._set_path(path)
        return path

    def _plan_from(self, pose: Pose2) -> F64:
        """The plan from ``pose``; where the path's first turn on the spot does not fit
        there (the base on its dock, its back to the dock), it first drives straight
        out ahead, as Nav2's drive-on-heading behaviour, to the nearest point (5 cm
        steps, ``leave_max`` m at most) where a whole turn fits, and plans from there."""
        pl, goal = self.planner, self.goal
        path = pl.plan(self.cm, pose[:2], goal[:2], pose[2], goal[2])
        if len(path) < 2 or self._turn_fits(pose, math.atan2(*(path[1] - path[0])[::-1])):
            return path
        c, s = math.cos(pose[2]), math.sin(pose[2])
        for d in np.arange(0.05, self.params.leave_max + 1e-9, 0.05):
            k = max(2, math.ceil(d / (0.5 * self.cm.resolution)) + 1)
            along = np.linspace(0.0, d, k)
            poses = np.stack([pose[0] + along * c, pose[1] + along * s, np.full(k, pose[2])], 1)
            # (not where it stands: on the dock the outline touches it)
            if not self.cm.footprint_clear(poses[1:], self.ctl.params.footprint_padding).all():
                break  # the way ahead is blocked: farther is no better
            out = (float(poses[-1, 0]), float(poses[-1, 1]), pose[2])
            if not self._turn_fits(out, pose[2] + math.pi, both=True):
                continue
            try:
                rest = pl.plan(self.cm, out[:2], goal[:2], pose[2], goal[2])
            except PlanError:
                continue
            lead = pl.densify(np.array([pose[:2], out[:2]], np.float64))
            return np.vstack([lead[:-1], rest])
        return path

    def _turn_fits(self, pose: Pose2, heading: float, both: bool = False) -> bool:
        """Whether the outline's sweep on the spot from ``pose`` to ``heading`` is clear
        (with ``both``, the whole turn either way: any heading)."""
        dh = wrap(heading - pose[2])
        if both:
            th = pose[2] + np.linspace(-math.pi, math.pi, 73)
        else:
            th = pose[2] + dh * np.linspace(0.0, 1.0, max(2, math.ceil(abs(dh) / 0.05) + 1))
        poses = np.stack([np.full(len(th), pose[0]), np.full(len(th), pose[1]), th], 1)
        return bool(self.cm.footprint_clear(poses, 0.0).all())

    def tick(self, t: float, pose: Pose2, dt: float, costmap_changed: bool) -> Tick:
        if self.state in ("reached", "failed"):
            return Tick((0.0, 0.0), self.state, 0.0, self.reason)
        self._pose = pose
        new_path: F64 | None = None
        remaining = self.ctl.remaining(pose)
        t_p, left, px, py = self._progress
        moved = math.hypot(pose[0] - px, pose[1] - py)
        pd = self.params.progress_dist
        if remaining < left - pd or moved >= pd or self.ctl._final_turn:
            self._progress = (t, remaining, pose[0], pose[1])
        elif t - t_p > self.params.progress_timeout:
            return self._fail(
                f"no progress: less than {self.params.progress_dist} m in "
                f"{self.params.progress_timeout:g} s"
            )
        if self.state == "driving":
            if costmap_changed and self._path_blocked():
                new_path = self._replan(pose)
                if new_path is None:
                    return self._recover(pose, dt, remaining)
            cmd, out = self.ctl.step(pose, dt, self.cm)
            if out == "arrived":
                self.state = "reached"
                # how far, as the user's check would ask (by the pose estimate: the
                # robot knows no better; ctrl_pose says the same by odometry)
                off = math.hypot(pose[0] - self.goal[0], pose[1] - self.goal[1])
                turn = abs(math.degrees(wrap(pose[2] - self.goal[2])))
                self.reason = f"by localization {off * 100:.1f} cm and {turn:.2f} deg from the goal"
                return Tick((0.0, 0.0), "reached", 0.0, self.reason, new_path)
            if out == "blocked":
                if self._blocked_since is None:
                    self._blocked_since = t
                    new_path = self._replan(pose) if new_path is None else new_path
                    if new_path is None:
                        return self._recover(pose, dt, remaining)
                elif t - self._blocked_since > self.params.blocked_patience:
                    self._blocked_since = None
                    self.reason = "the way ahead is blocked"
                    return self._recover(pose, dt, remaining)
            else:
                self._blocked_since = None
            return Tick(cmd, "driving", remaining, "", new_path)
        return self._recover(pose, dt, remaining)

    def _recover(self, pose: Pose2, dt: float, remaining: float) -> Tick:
        if self.state != "recovering":
            self.state = "recovering"
            self.behaviour = None
        if self.behaviour is None:
            self.behaviour = self.rec.next(self.ctl.cmd)
            if self.behaviour is None:
                return self._fail(
                    f"blocked: no clear path after {self.rec.rounds} rounds of stop, back up "
                    f"and replan ({self.reason})"
                )
        cmd, done = self.behaviour.step(pose, dt, self.cm)
        self.ctl.cmd = cmd
        reason = f"{self.behaviour.name} ({self.reason})"
        if done:
            self.behaviour = None
            path = self._replan(pose)
            if path is not None and not self._path_blocked():
                self.state = "driving"
                self._blocked_since = None
                self.ctl.reset()
                return Tick((0.0, 0.0), "driving", self.ctl.remaining(pose), "", path)
        return Tick(cmd, "recovering", remaining, reason)

    def _fail(self, reason: str) -> Tick:
        self.state = "failed"
        pose = self._pose
        if pose is not None:  # how far from the goal it gave up (by localization)
            off = math.hypot(pose[0] - self.goal[0], pose[1] - self.goal[1])
            turn = abs(math.degrees(wrap(pose[2] - self.goal[2])))
            reason += f"; stopped {off * 100:.1f} cm and {turn:.1f} deg from the goal"
        self.reason = reason
        return Tick((0.0, 0.0), "failed", 0.0, reason)
