"""The typed layer: one object per part of the robot, built on the catalog.

>>> with connect() as robot:                                   # doctest: +SKIP
...     robot.left_arm.move_joint([0.1, 0.2, 0, -0.5, 0, 0, 0]).result(timeout=30)
...     pose = robot.left_arm.pose.copy(); pose[2] += 0.05
...     robot.left_arm.move_line(pose).result(timeout=30)
...     robot.neck.move_joint([0.3, 0.0]).wait(timeout=10)
...     robot.left_hand.close().wait(timeout=5)
...     robot.base.drive(0.2, 0.1, duration=2.0)
...     print(robot.state.q, robot.state.age)

Arms, both arms, the torso and the whole body are motion groups of
``/control/move_robot``: each motion returns a :class:`Motion` (``wait``, ``done``,
``result``, ``cancel``, a context manager), and ``stream()`` opens a stream with
Start*Streaming, sends frames with its request_id and closes it with
``streaming_finished``. The neck and the waist have no motion group (ruling 3): they move
through ``/control/joint_position``, and so do hands and grippers through their topics;
those return a :class:`Reach`, which follows the feedback until the joints are there (or
have stopped short, e.g. a hand closed on an object).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal

from schemas import (
    HAND_JOINTS,
    JOINT_NAMES,
    MOTION_GROUPS,
    MoveRobot_Goal,
    canonical_hand_joint,
)

from ..transport.errors import EndpointUnavailable, StaleState, Timeout
from .handles import MOVE, Motion, Reach, Stream, floats
from .navigation import Navigation
from .subscription import Subscription

if TYPE_CHECKING:
    from .handles import ArrayLike
    from .robot import Robot
    from .state import Array

HAND_MODES = {"position": 0, "velocity": 1, "current": 2}
#: Seconds the first read of a feed (``robot.state``, ``part.q`` ...) waits for its first
#: message after subscribing (once per feed; a loaded machine took over 2 s). The async
#: face never waits (0).
FIRST_WAIT = 5.0


class Feeds:
    """The topics the parts read, each subscribed once, on first use."""

    def __init__(self, robot: Robot) -> None:
        self._robot = robot
        self._subs: dict[str, Subscription] = {}
        self._lock = threading.Lock()

    def get(self, name: str) -> Subscription:
        with self._lock:
            s = self._subs.get(name)
            if s is None or s.closed:
                s = self._subs[name] = self._robot.subscribe(name, keep=1)
            return s

    def latest(self, name: str, max_age: float, first: float = FIRST_WAIT) -> Any:
        """The newest message of ``name``; StaleState if it is older than ``max_age`` s
        (or none came within ``first`` s of the first read); EndpointUnavailable at once
        if the gateway does not serve it (a part this robot lacks)."""
        if not self._robot.available(name):
            raise EndpointUnavailable(
                "unavailable",
                f"{name} is not served by this gateway (its _gateway/info says so; "
                "`rgw info` lists what is)",
            )
        s = self.get(name)
        if s.count == 0:
            if first <= 0:
                raise StaleState(
                    "stale_state", f"{name}: no message has arrived yet since subscribing"
                )
            try:
                s.wait(first)
            except Timeout:
                raise StaleState(
                    "stale_state", f"{name}: no message within {first:g} s of subscribing"
                ) from None
        age = time.monotonic() - s.received_at
        if age > max_age:
            raise StaleState(
                "stale_state",
                f"{name}: the newest message is {age:.2f} s old, over the {max_age:g} s "
                "bound (max_state_age); is the gateway there?",
            )
        return s.latest()


class Group:
    """A motion group of /control/move_robot: ``move_joint``, ``stream``."""

    def __init__(self, robot: Robot, group: str) -> None:
        self.robot = robot
        self.group = group
        self.joints: tuple[str, ...] = MOTION_GROUPS[group]

    @property
    def q(self) -> Array:
        """The group's joint positions now (rad), from ``robot.state``."""
        return self.robot.state.joints(self.group)

    def move_joint(self, q: ArrayLike, timeout: float = 10.0) -> Motion:
        """Move the group's joints to ``q`` (rad, in ``joints`` order), planned within
        the limits; queued behind the motions before it (ruling 6)."""
        return self._move("MoveJoint", floats(q, len(self.joints), "move_joint"), timeout)

    def stream(self, timeout: float = 10.0) -> Stream:
        """Joint streaming: ``with group.stream() as s: s.send(q)`` (ruling 7)."""
        return Stream(self.robot, self.group, "StartJointStreaming", timeout)

    def _move(self, type_: str, target: list[float], timeout: float) -> Motion:
        goal = self.robot._as(
            MoveRobot_Goal, {"type": type_, "motion_group": self.group, "target": target}
        )
        return Motion(self.robot.send_goal(MOVE, goal, timeout=timeout), f"{type_} {self.group}")


class Arm(Group):
    """An arm (``Primary`` left, ``Secondary`` right) or both: joint and line moves,
    joint or pose streams; ``pose`` is [x, y, z, qw, qx, qy, qz] (14 for both arms)."""

    @property
    def pose(self) -> Array:
        import numpy as np

        st = self.robot.state
        if self.group == "Primary":
            return st.left_pose.copy()
        if self.group == "Secondary":
            return st.right_pose.copy()
        return np.concatenate([st.left_pose, st.right_pose])

    def move_line(self, pose: ArrayLike, timeout: float = 10.0) -> Motion:
        """Move the tool in a straight line to ``pose`` ([x, y, z, qw, qx, qy, qz], m;
        left then right for both arms)."""
        n = 14 if self.group == "BothArms" else 7
        return self._move("MoveLine", floats(pose, n, "move_line"), timeout)

    def stream(self, timeout: float = 10.0, kind: Literal["joint", "pose"] = "joint") -> Stream:
        """A joint stream, or with ``kind="pose"`` a tool-pose stream."""
        t = "StartEEPoseStreaming" if kind == "pose" else "StartJointStreaming"
        return Stream(self.robot, self.group, t, timeout)


class Torso(Group):
    """ANKLE, KNEE, BUTTOCK (ruling 3); ``pose`` and ``move_line`` use [x, z, ry]."""

    @property
    def pose(self) -> Array:
        return self.robot.state.torso_pose.copy()

    def move_line(self, pose: ArrayLike, timeout: float = 10.0) -> Motion:
        return self._move("MoveLine", floats(pose, 3, "move_line"), timeout)


class Joints:
    """Joints without a motion group (the neck, the waist) through
    /control/joint_position; ``move_joint`` returns a :class:`Reach`."""

    def __init__(self, robot: Robot, names: tuple[str, ...]) -> None:
        self.robot = robot
        self.joints = names
        self._idx = [JOINT_NAMES.index(n) for n in names]

    @property
    def q(self) -> Array:
        return self.robot.state.q[self._idx]

    def move_joint(self, q: ArrayLike, tol: float = 0.005) -> Reach:
        import numpy as np

        target = floats(q, len(self.joints), "move_joint", "position")
        feed = self.robot._feeds.get("/feedback/joint")

        def read(m: Any) -> Array:
            return np.array([m.position[m.name.index(n)] for n in self.joints])

        reach = Reach(feed, read, np.array(target), tol, lambda p: self._send(list(p)))
        self._send(target)
        return reach

    def _send(self, q: list[float]) -> None:
        self.robot.publish("/control/joint_position", {"name": list(self.joints), "position": q})


class _Tool:
    def __init__(self, robot: Robot, kind: str, side: str) -> None:
        self.robot = robot
        self.command = f"/control/{kind}/{side}"
        self.feedback = f"/feedback/{kind}/{side}"

    def _check(self) -> None:
        if not self.robot.available(self.command):
            other = "grippers" if "hand" in self.command else "hands"
            raise EndpointUnavailable(
                "unavailable",
                f"{self.command} is not served by this gateway (does the robot have "
                f"{other}? try robot.{'left_gripper' if other == 'grippers' else 'left_hand'})",
            )

    @property
    def state(self) -> Any:
        """The newest feedback (HandState / GripperState); StaleState if too old."""
        return self.robot._feeds.latest(self.feedback, self.robot.max_state_age)

    def _reach(self, names: list[str], target: Array | None, tol: float, mode: int) -> Reach:
        import numpy as np

        feed = self.robot._feeds.get(self.feedback)

        def read(m: Any) -> Array:
            canon = [canonical_hand_joint(n) or n for n in m.name]
            return np.array([m.position[canon.index(n)] for n in names])

        return Reach(feed, read, target, tol, lambda p: self._send(names, list(p), 0))

    def _send(self, names: list[str], values: list[float], mode: int) -> None:
        raise NotImplementedError


class Hand(_Tool):
    """A dexterous hand: ``set``, ``close``, ``open`` (percent, 0 open, 100 closed)."""

    def __init__(self, robot: Robot, side: str) -> None:
        super().__init__(robot, "hand", side)

    def set(
        self,
        values: Mapping[str, float] | ArrayLike,
        mode: Literal["position", "velocity", "current"] = "position",
        tol: float = 2.0,
    ) -> Reach:
        """``values`` by joint name (any subset, ruling 2's spellings) or six values in
        HAND_JOINTS order; position 0-100 %, velocity / current -100-100 %."""
        import numpy as np

        if isinstance(values, Mapping):
            names = [canonical_hand_joint(n) or n for n in values]
            vals = [float(v) for v in values.values()]
        else:
            names, vals = list(HAND_JOINTS), floats(values, 6, "set", "value")
        self._check()
        target = np.array(vals) if mode == "position" else None
        reach = self._reach(names, target, tol, HAND_MODES[mode])
        self._send(names, vals, HAND_MODES[mode])
        return reach

    def close(self, percent: float = 100.0) -> Reach:
        return self.set([percent] * 6)

    def open(self) -> Reach:
        return self.set([0.0] * 6)

    def _send(self, names: list[str], values: list[float], mode: int) -> None:
        self.robot.publish(self.command, {"name": names, "mode": mode, "value": values})


class Gripper(_Tool):
    """A parallel gripper: ``set(percent)``, ``close``, ``open`` (0 open, 100 closed)."""

    def __init__(self, robot: Robot, side: str) -> None:
        super().__init__(robot, "gripper", side)

    def set(self, percent: float, tol: float = 2.0) -> Reach:
        import numpy as np

        self._check()
        reach = self._reach(["FINGER"], np.array([float(percent)]), tol, 0)
        self._send(["FINGER"], [float(percent)], 0)
        return reach

    def close(self) -> Reach:
        return self.set(100.0)

    def open(self) -> Reach:
        return self.set(0.0)

    def _send(self, names: list[str], values: list[float], mode: int) -> None:
        self.robot.publish(self.command, {"name": names, "position": values})


class Base:
    """The swerve base: ``drive(vx, wz)`` and ``stop()`` through /control/cmd_vel,
    ``navigate_to(x, y, yaw)`` through /control/nav2_pose, ``odom``."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot

    def drive(self, vx: float, wz: float = 0.0, duration: float | None = None) -> None:
        """Send one velocity command (m/s forward, rad/s left; each in [-1, 1]): the
        base's watchdog stops it unless commands keep coming. With ``duration``, send
        them at 10 Hz for that long, then stop."""
        cmd = {"linear": {"x": float(vx)}, "angular": {"z": float(wz)}}
        self.robot.publish("/control/cmd_vel", cmd)
        if duration is None:
            return
        end = time.monotonic() + duration
        try:
            while (left := end - time.monotonic()) > 0:
                time.sleep(min(0.1, left))
                self.robot.publish("/control/cmd_vel", cmd)
        finally:
            self.stop()

    def stop(self) -> None:
        self.robot.publish("/control/cmd_vel", {})

    def navigate_to(self, x: float, y: float, yaw: float = 0.0) -> Navigation:
        """Send a /control/nav2_pose goal: the pose (m, m, rad) in ``map``, reached
        around obstacles with a coarse final heading (AUTONOMOUS mode). Returns a
        :class:`~.navigation.Navigation` that follows it on ``_gateway/navigation``:
        ``result(timeout)``, ``wait``, ``cancel()`` (a zero cmd_vel, ruling 16)."""
        return Navigation(self.robot, x, y, yaw)

    @property
    def odom(self) -> Any:
        """The newest /feedback/odom (nav_msgs/Odometry); StaleState if too old."""
        return self.robot._feeds.latest("/feedback/odom", self.robot.max_state_age)
