"""Navigation inside the estimators' process: the costmap, the goal, the control ticks.

:class:`NavEngine` runs beside the :class:`~.engine.Engine` in the estimators' process
(:mod:`.worker`), so planning and control never take the gateway's GIL from the 1 kHz
loop, and it sees what localization sees at no extra cost: every scan the engine
processes is also added to the costmap's obstacle layer, at the pose the filter just
estimated. Control ticks on the odometry's clock (the robot's time, so a simulation run
faster than real time is controlled at the same rate in its own time): at most every
``period`` s of it, with the pose ``T_map_odom T_odom_base`` of the newest odometry.

It sends the parent ``("nav_tick", goal_id, vx, wz, state, distance_remaining,
reason)`` each tick (one message: the parent's receiving thread shares the GIL with the
control loop) and ``("nav_path", goal_id, path)`` when the path changes; the parent
drives the base and publishes the status.
Commands (``nav_goal``, ``nav_cancel``) come as the worker's calls.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .costmap import Costmap
from .engine import Engine
from .map_store import GridMap
from .nav_task import NavTask
from .planner import PlanError
from .scan import Scan
from .se2 import Pose2, compose

PERIOD_S = 0.04  # 25 Hz of the robot's time


class NavEngine:
    def __init__(self, send: Callable[..., None], period: float = PERIOD_S) -> None:
        self.send = send
        self.period = period
        self.costmap: Costmap | None = None
        self._grid_key: Any = None
        self.task: NavTask | None = None
        self._t_odom = 0.0
        self._t_tick = -1e9
        self._changed = False
        self.tick_wall: list[float] = []  # seconds per tick (for benchmarks)
        self.plan_wall: list[float] = []

    # --- calls ------------------------------------------------------------------------

    def nav_goal(self, eng: Engine, goal_id: int, goal: Pose2, grid: GridMap, key: Any) -> Any:
        """Plan to ``goal`` on ``grid`` (``key`` names the map: the obstacle layer is kept
        while it stays the same). Returns the path as a list of (x, y), or raises
        :class:`PlanError` with the reason."""
        if self._grid_key != key or self.costmap is None:
            self.costmap = Costmap(grid)
            self._grid_key = key
        pose = self.pose(eng)
        if pose is None:
            raise PlanError("the robot is not localized")
        if eng.health.state == "lost":
            raise PlanError(f"localization is lost: {eng.health.reason()}; relocalize first")
        task = NavTask(goal_id, goal, self.costmap)
        t0 = time.perf_counter()
        try:
            path = task.plan(pose, self._t_odom)
        finally:
            self.plan_wall.append(time.perf_counter() - t0)
        self.task = task
        self._t_tick = self._t_odom
        return path

    def nav_cancel(self, eng: Engine, goal_id: int) -> bool:
        if self.task is not None and self.task.goal_id == goal_id:
            self.task = None
            return True
        return False

    def nav_stats(self, eng: Engine) -> dict[str, list[float]]:
        return {"tick_s": list(self.tick_wall), "plan_s": list(self.plan_wall)}

    # --- inputs -----------------------------------------------------------------------

    def pose(self, eng: Engine) -> Pose2 | None:
        est = eng.estimate
        if est is None or eng.state != "localizing":
            return None
        return compose(est.map_odom, eng.odom.last_wheel)

    def on_odom(self, t: float) -> None:
        self._t_odom = t

    def on_scan(self, eng: Engine, scan: Scan) -> None:
        if self.costmap is None or eng.estimate is None or eng.state != "localizing":
            return
        if eng.health.lost:  # at a wrong pose its obstacles would be painted elsewhere
            return
        if abs(eng.estimate.stamp - scan.stamp) > 1e-6:
            wheel = eng.odom.wheel_at(scan.stamp)
            if wheel is None:
                return
            pose = compose(eng.estimate.map_odom, wheel)
        else:
            pose = eng.estimate.pose
        if self.costmap.integrate(pose, scan):
            self._changed = True

    def tick(self, eng: Engine) -> None:
        task = self.task
        # half an odometry interval (10 ms) early at most: stamps every 20 ms would
        # otherwise alias a 40 ms period to 60 ms
        if task is None or self._t_odom - self._t_tick < self.period - 0.009:
            return
        dt = min(self._t_odom - self._t_tick, 0.25)
        self._t_tick = self._t_odom
        pose = self.pose(eng)
        if pose is None:
            self.task = None
            self.send("nav_tick", task.goal_id, 0.0, 0.0, "failed", 0.0, "localization stopped")
            return
        if eng.health.lost:  # never drive on a pose the scans contradict
            self.task = None
            why = f"localization is lost: {eng.health.reason()}"
            self.send("nav_tick", task.goal_id, 0.0, 0.0, "failed", 0.0, why)
            return
        t0 = time.perf_counter()
        out = task.tick(self._t_odom, pose, dt, self._changed)
        self._changed = False
        self.tick_wall.append(time.perf_counter() - t0)
        if len(self.tick_wall) > 5000:
            del self.tick_wall[:1000]
        gid = task.goal_id
        if out.path is not None:
            self.send("nav_path", gid, np.asarray(out.path).tolist())
        self.send("nav_tick", gid, out.cmd[0], out.cmd[1], out.state, out.distance, out.reason)
        if out.state in ("reached", "failed"):
            self.task = None
