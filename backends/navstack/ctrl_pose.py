"""``/control/ctrl_pose``: a goal relative to the base's pose now (ruling 17).

The goal (frame ``base_footprint``, or empty for the same; planar, a unit quaternion:
checked by the schema) is composed with the odometry pose at its arrival and driven as
turn, straight line, turn (:mod:`.relative_motion`; a target behind the base is
reached backwards) by :class:`~.base_driver.BaseDriver`, closed on ``/feedback/odom``,
off the 1 kHz loop. It runs with the ``navigation`` node (AUTONOMOUS mode, ruling 11);
in another mode it answers ``unavailable`` (an ``_gateway/events`` record) naming the
mode, and the base does not move.

It reports on ``_gateway/navigation`` (source ``ctrl_pose``) through the navigator's
:class:`~.goal_status.GoalStatus`: ``driving`` with the straight-line distance left,
then ``reached`` (the odometry's final error in ``reason``), ``failed`` (an obstacle
within 0.25 m in the direction of motion, a stall, a protective stop: ``reason``) or
``canceled``: by a newer goal from any source, a client's ``/control/cmd_vel`` or
``/control/omni_chassis`` (ruling 16), or leaving AUTONOMOUS.
"""

from __future__ import annotations

import math
import threading
from typing import Any, Final

from gateway.provider import Hub, Provider
from schemas import CommandError, Header, PoseStamped

from .base_driver import BaseDriver
from .relative_motion import MotionParams, steps_to
from .se2 import Pose2, relative, wrap, yaw_of_quaternion
from .stack import NavStack

GOAL: Final = "/control/ctrl_pose"
NODE: Final = "navigation"


class CtrlPose(Provider):
    """The provider of ``/control/ctrl_pose`` (see the module). ``nav`` is the navigator,
    whose ``status`` (a GoalStatus) every base goal reports through."""

    provides = frozenset({GOAL})

    def __init__(
        self, stack: NavStack, driver: BaseDriver, nav: Any, params: MotionParams | None = None
    ) -> None:
        self.stack = stack
        self.driver = driver
        self.nav = nav
        self.params = params or MotionParams()

    def start(self, hub: Hub) -> None:
        super().start(hub)
        self.driver.start(hub)

    def available(self, name: str) -> bool:
        return NODE in self.stack.running

    def on_command(self, name: str, msg: Any) -> None:
        if name != GOAL:
            super().on_command(name, msg)
            return
        self.stack.require(NODE, name)
        status = self.nav.status
        odom = self.driver.odometry()
        if status is None or odom is None:
            raise CommandError("not_ready", "ctrl_pose: no odometry from the base yet")
        p, q = msg.pose.position, msg.pose.orientation
        rel: Pose2 = (p.x, p.y, yaw_of_quaternion(q.x, q.y, q.z, q.w))
        start = odom[1]
        steps = steps_to(start, rel, self.params)
        cancel = threading.Event()
        goal = PoseStamped(
            header=Header(stamp=msg.header.stamp, frame_id="base_footprint"), pose=msg.pose
        )
        gid = status.begin(
            "ctrl_pose",
            goal,
            "driving",
            on_cancel=lambda _reason: cancel.set(),
            distance_remaining=math.hypot(rel[0], rel[1]),
        )
        threading.Thread(
            target=self._run,
            args=(gid, start, rel, steps, cancel),
            name=f"ctrl-pose-{gid}",
            daemon=True,
        ).start()

    def _run(self, gid: int, start: Pose2, rel: Pose2, steps: Any, cancel: threading.Event) -> None:
        status = self.nav.status

        def tick(_step: Any, remaining_m: float) -> None:
            status.update(gid, distance_remaining=remaining_m)

        out = self.driver.run(steps, cancel, self.params, guard=True, on_tick=tick)
        if out.why == "canceled":
            return  # the canceller ends the goal (GoalStatus.cancel)
        if not out.ok:
            status.finish(gid, "failed", out.reason)
            return
        # how far the odometry says the base ended from the goal
        odom = self.driver.odometry()
        err = relative(rel, relative(start, odom[1])) if odom is not None else (0.0, 0.0, 0.0)
        status.finish(
            gid,
            "reached",
            f"by odometry {math.hypot(err[0], err[1]) * 100:.1f} cm and "
            f"{abs(math.degrees(wrap(err[2]))):.2f} deg from the goal",
        )
