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

import contextlib
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from schemas import (
    HAND_JOINTS,
    JOINT_NAMES,
    MOTION_GROUPS,
    STATUS_CANCELED,
    STATUS_NAMES,
    STATUS_SUCCEEDED,
    MoveRobot_Goal,
    MoveRobot_Result,
    canonical_hand_joint,
)

from ..transport.errors import EndpointUnavailable, GatewayError, GoalFailed, StaleState, Timeout
from .goals import Goal
from .state import Array
from .subscription import Subscription

if TYPE_CHECKING:
    from .robot import Robot

MOVE = "/control/move_robot"
STREAM = "/control/streaming_command"
ArrayLike = Sequence[float] | npt.NDArray[np.floating[Any]]
HAND_MODES = {"position": 0, "velocity": 1, "current": 2}


def _floats(values: ArrayLike, n: int, what: str) -> list[float]:
    out = [float(v) for v in np.asarray(values, dtype=float).ravel()]
    if len(out) != n:
        raise ValueError(f"{what} takes {n} values, got {len(out)}")
    return out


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

    def latest(self, name: str, max_age: float, first: float = 2.0) -> Any:
        """The newest message of ``name``; StaleState if it is older than ``max_age`` s
        (or none came within ``first`` s of the first read)."""
        s = self.get(name)
        if s.count == 0:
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


class Motion:
    """A motion of /control/move_robot (see the module)."""

    def __init__(self, goal: Goal, what: str) -> None:
        self.goal = goal
        self.what = what

    def __repr__(self) -> str:
        return f"<Motion {self.what} status {STATUS_NAMES.get(self.status, self.status)}>"

    @property
    def goal_id(self) -> str:
        return self.goal.goal_id

    @property
    def status(self) -> int:
        return self.goal.status

    @property
    def progress(self) -> float:
        """The latest feedback's progress, 0 to 1."""
        fb = self.goal.feedback
        return float(fb[-1].progress) if fb else 0.0

    def done(self) -> bool:
        return self.goal.done()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` s for the end; True if it ended. Ctrl-C cancels it."""
        return self.goal.wait(timeout)

    def cancel(self, timeout: float = 5.0) -> None:
        self.goal.cancel(timeout)

    def result(self, timeout: float | None = None) -> MoveRobot_Result:
        """The Result of a motion that succeeded; GoalFailed (``.result`` says why) if it
        ended ABORTED or CANCELED; Timeout, GatewayLost, GoalUnknown as Goal.result."""
        return self._typed(self.goal.result(timeout))

    def _typed(self, raw: Any) -> MoveRobot_Result:
        res: MoveRobot_Result = raw.result
        if raw.status == STATUS_SUCCEEDED and res.success:
            return res
        code = "canceled" if raw.status == STATUS_CANCELED else "aborted"
        # (success = false is a failure whatever the status says; ruling 22)
        raise GoalFailed(
            code,
            f"{self.what} failed: {res.message or STATUS_NAMES.get(raw.status, raw.status)}",
            result=res,
            status=raw.status,
        )

    def __enter__(self) -> Motion:
        return self

    def __exit__(self, *exc: object) -> None:
        self.goal._cancel_quietly()


class Reach:
    """A command sent on a topic and followed on its feedback: done when every joint is
    within ``tol`` of the target, or when they have stopped moving (by less than half
    ``tol`` over ``settle_s``) short of it. ``cancel()`` holds them where they are."""

    def __init__(
        self,
        feed: Subscription,
        read: Callable[[Any], Array],
        target: Array | None,
        tol: float,
        hold: Callable[[Array], None],
        settle_s: float = 0.5,
    ) -> None:
        self._feed, self._read, self.target, self.tol = feed, read, target, tol
        self._hold, self._settle_s = hold, settle_s
        self._ref_t = time.monotonic()
        self._ref: Array | None = None
        self._seen = feed.count
        self.position: Array | None = None
        self.reached = False
        self._done = False

    def _update(self) -> None:
        if self._done or self._feed.count == self._seen:
            return
        msg = self._feed.latest()
        p = self._read(msg)
        now = time.monotonic()
        self.position = p
        if self.target is not None and np.all(np.abs(p - self.target) <= self.tol):
            self.reached = self._done = True
        elif self._ref is None or np.max(np.abs(p - self._ref), initial=0.0) > self.tol / 2:
            self._ref, self._ref_t = p, now
        elif now - self._ref_t > self._settle_s:
            self._done = True

    def done(self) -> bool:
        self._update()
        return self._done

    def wait(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` s (None: for ever); True once done. Ctrl-C holds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while not self.done():
                left = 0.1 if deadline is None else min(0.1, deadline - time.monotonic())
                if left <= 0:
                    return False
                with contextlib.suppress(Timeout):
                    self._feed.wait(left)
        except KeyboardInterrupt:
            self.cancel()
            raise
        return True

    def result(self, timeout: float | None = None) -> Array:
        """Where the joints ended; Timeout if they are still moving at ``timeout``."""
        if not self.wait(timeout):
            raise Timeout("timeout", f"still moving after {timeout:g} s")
        assert self.position is not None
        return self.position

    def cancel(self) -> None:
        if not self.done() and self.position is not None:
            self._hold(self.position)
            self._done = True

    def __enter__(self) -> Reach:
        return self

    def __exit__(self, *exc: object) -> None:
        self.cancel()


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
        return self._move("MoveJoint", _floats(q, len(self.joints), "move_joint"), timeout)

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
        return self._move("MoveLine", _floats(pose, n, "move_line"), timeout)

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
        return self._move("MoveLine", _floats(pose, 3, "move_line"), timeout)


class Stream:
    """An open stream: ``send(position)`` sends one frame with the stream's request_id;
    leaving the ``with`` block (or ``close()``) ends it with ``streaming_finished``.
    Frames must keep coming: the robot holds if none arrives for a watchdog period."""

    def __init__(self, robot: Robot, group: str, start: str, timeout: float) -> None:
        self.robot, self.group, self.start, self.timeout = robot, group, start, timeout
        self.request_id = 0

    def open(self) -> Stream:
        goal = {"type": self.start, "motion_group": self.group}
        res = Motion(self.robot.send_goal(MOVE, goal, timeout=self.timeout), self.start)
        self.request_id = res.result(self.timeout).request_id
        return self

    def send(self, position: ArrayLike) -> None:
        if not self.request_id:
            raise ValueError("the stream is not open: use `with part.stream() as s:`")
        xs = [float(v) for v in np.asarray(position, dtype=float).ravel()]
        self.robot.publish(STREAM, {"request_id": self.request_id, "position": xs})

    def close(self) -> None:
        if self.request_id:
            rid, self.request_id = self.request_id, 0
            self.robot.publish(STREAM, {"request_id": rid, "streaming_finished": True})

    def __enter__(self) -> Stream:
        return self.open()

    def __exit__(self, exc_type: object, *exc: object) -> None:
        try:
            self.close()
        except GatewayError:
            if exc_type is None:  # do not hide what ended the block
                raise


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
        target = _floats(q, len(self.joints), "move_joint")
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
        if isinstance(values, Mapping):
            names = [canonical_hand_joint(n) or n for n in values]
            vals = [float(v) for v in values.values()]
        else:
            names, vals = list(HAND_JOINTS), _floats(values, 6, "set")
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
    """The swerve base through /control/cmd_vel: ``drive(vx, wz)``, ``stop()``, ``odom``."""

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

    @property
    def odom(self) -> Any:
        """The newest /feedback/odom (nav_msgs/Odometry); StaleState if too old."""
        return self.robot._feeds.latest("/feedback/odom", self.robot.max_state_age)
