"""Runs :mod:`.relative_motion` steps on the base, one odometry sample at a time.

:class:`BaseDriver` taps ``/feedback/odom`` and the two scans inside the gateway (the
taps run on the 1 kHz loop's thread and only keep a reference to the message); the
motion runs on the caller's thread, woken by each odometry sample (50 Hz of the robot's
clock, so it keeps pace with a simulation faster or slower than real time), and sends
its twist through the backend's own command interface (``Backend.on_command``, as the
navigator does, so it is never taken for a client's command).

A run ends when its steps are done, when its ``cancel`` event is set (the base is told
to stop at once: zero twist, braked by the base's own limits), when an obstacle comes
within the clearance in the direction of motion (the guard, :func:`.relative_motion.
blocked`), when ``until()`` says so (docking: the contacts touch), when the base makes no
progress (stalled), when the scans or the odometry stop, or when the base refuses the
command (a protective stop).
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from gateway.provider import Hub, Provider
from schemas import CommandError, Twist, Vector3

from .relative_motion import MotionParams, Step, blocked, command
from .scan import Scan
from .se2 import Pose2, yaw_of_quaternion

#: the robot's clock: odometry older than this, or a scan, stops the motion
ODOM_TIMEOUT_S: Final = 1.0  # wall seconds without a new odometry sample
SCAN_MAX_AGE_S: Final = 0.5  # robot seconds
#: robot seconds a run waits, at rest, for both lidars' first scans (a goal that comes
#: right after start-up, before the rear lidar's first scan, is not "stopped" scans)
SCAN_WAIT_S: Final = 1.0
#: no progress (m or rad) over this long ends a step as stalled
STALL_S: Final = 3.0
STALL_PROGRESS: Final = (0.005, math.radians(0.5))

Tick = Callable[[Step, float], None]


@dataclass(frozen=True)
class Outcome:
    ok: bool
    reason: str = ""
    #: "done", "canceled", "blocked", "until", "stalled", "failed"
    why: str = "done"


def _stamp(msg: Any) -> float:
    t = msg.header.stamp
    return float(t.sec + 1e-9 * t.nanosec)


class BaseDriver:
    """Relative motions of the base (see the module); ``base`` is the backend whose
    ``on_command`` drives it."""

    def __init__(self, base: Provider | None) -> None:
        self.base = base
        self._odom: Any = None
        self._scans: dict[str, Any] = {}
        self._cached: dict[str, tuple[float, Scan]] = {}
        self._new_odom = threading.Condition()
        self._started = False

    def start(self, hub: Hub) -> None:
        """Tap the robot's topics (once, however many providers share this driver)."""
        if self._started:
            return
        self._started = True
        hub.tap("/feedback/odom", self._on_odom)
        hub.tap("/laser_scan/front", lambda m: self._scans.__setitem__("front", m))
        hub.tap("/laser_scan/rear", lambda m: self._scans.__setitem__("rear", m))

    def _on_odom(self, msg: Any) -> None:  # on the loop's thread: keep it short
        self._odom = msg
        with self._new_odom:
            self._new_odom.notify_all()

    # --- reading ----------------------------------------------------------------------

    def odometry(self) -> tuple[float, Pose2] | None:
        """(stamp, (x, y, yaw)) of the newest odometry sample."""
        m = self._odom
        if m is None:
            return None
        p, q = m.pose.pose.position, m.pose.pose.orientation
        return _stamp(m), (p.x, p.y, yaw_of_quaternion(q.x, q.y, q.z, q.w))

    def speed(self) -> tuple[float, float]:
        """|linear| (m/s) and |angular| (rad/s) speed of the base by odometry now."""
        m = self._odom
        if m is None:
            return 0.0, 0.0
        t = m.twist.twist
        return math.hypot(t.linear.x, t.linear.y), abs(t.angular.z)

    def raw_scan(self, which: str) -> Any:
        """The newest ``front`` or ``rear`` LaserScan message (None before the first)."""
        return self._scans.get(which)

    def wait_odometry(self, after: float, timeout: float = ODOM_TIMEOUT_S) -> tuple[float, Pose2]:
        """The first odometry sample stamped after ``after``; raises TimeoutError."""
        with self._new_odom:
            ok = self._new_odom.wait_for(
                lambda: self._odom is not None and _stamp(self._odom) > after, timeout
            )
        got = self.odometry()
        if not ok or got is None:
            raise TimeoutError("no odometry from the base")
        return got

    def scan(self, which: str) -> Scan | None:
        """The newest ``front`` or ``rear`` scan as points in ``base_footprint``."""
        m = self._scans.get(which)
        if m is None:
            return None
        t = _stamp(m)
        hit = self._cached.get(which)
        if hit is not None and hit[0] == t:
            return hit[1]
        s = Scan.from_ranges(
            t,
            m.header.frame_id,
            np.asarray(m.ranges, np.float64),
            m.angle_min,
            m.angle_increment,
            m.range_min,
            m.range_max,
        )
        self._cached[which] = (t, s)
        return s

    def points(self, now: float) -> NDArray[np.float64] | None:
        """Both scans' points (N, 2) in ``base_footprint``; None when one is stale."""
        out = []
        for which in ("front", "rear"):
            s = self.scan(which)
            if s is None or now - s.stamp > SCAN_MAX_AGE_S:
                return None
            out.append(s.points)
        return np.concatenate(out)

    def scans_missing(self, now: float) -> str:
        """Which scans :meth:`points` lacks at ``now``, in words ("" if none)."""
        out = []
        for which in ("front", "rear"):
            s = self.scan(which)
            if s is None:
                out.append(f"no scan from the {which} lidar yet")
            elif now - s.stamp > SCAN_MAX_AGE_S:
                out.append(
                    f"the {which} lidar's scans stopped (the newest is {now - s.stamp:.2f} s "
                    f"old; at most {SCAN_MAX_AGE_S:g} s)"
                )
        return "; ".join(out)

    # --- driving ----------------------------------------------------------------------

    def drive(self, vx: float, wz: float) -> None:
        """Command the base (raises CommandError when it refuses: a protective stop)."""
        if self.base is None:
            raise CommandError("unavailable", "no base to drive on this robot")
        self.base.on_command("/control/cmd_vel", Twist(linear=Vector3(x=vx), angular=Vector3(z=wz)))

    def halt(self) -> None:
        with contextlib.suppress(CommandError):  # a protective stop has stopped it already
            self.drive(0.0, 0.0)

    def run(
        self,
        steps: Sequence[Step],
        cancel: threading.Event,
        params: MotionParams,
        guard: bool = True,
        until: Callable[[], bool] | None = None,
        on_tick: Tick | None = None,
    ) -> Outcome:
        """Drive ``steps`` one after the other (see the module); the base is at rest (told
        to stop) when this returns."""
        try:
            return self._run(steps, cancel, params, guard, until, on_tick)
        finally:
            self.halt()

    def _run(
        self,
        steps: Sequence[Step],
        cancel: threading.Event,
        p: MotionParams,
        guard: bool,
        until: Callable[[], bool] | None,
        on_tick: Tick | None,
    ) -> Outcome:
        got = self.odometry()
        if got is None:
            return Outcome(False, "no odometry from the base", "failed")
        t = t_begin = got[0]
        for i, step in enumerate(steps):
            best, best_t = math.inf, t
            while True:
                if cancel.is_set():
                    return Outcome(False, "canceled", "canceled")
                try:
                    t, pose = self.wait_odometry(t)
                except TimeoutError as e:
                    return Outcome(False, str(e), "failed")
                if until is not None and until():
                    return Outcome(True, "", "until")
                vx, wz, remaining, done = command(step, pose, p)
                if on_tick is not None:  # the straight-line distance left, m
                    here = remaining if step.kind == "line" else 0.0
                    on_tick(step, here + sum(s.length for s in steps[i + 1 :]))
                if done:
                    break
                if remaining < best - STALL_PROGRESS[step.kind == "turn"]:
                    best, best_t = remaining, t
                elif t - best_t > STALL_S:
                    what = "m" if step.kind == "line" else "rad"
                    return Outcome(
                        False,
                        f"stalled: no progress for {STALL_S:g} s with {remaining:.3f} {what} "
                        f"of a {step.kind} to go",
                        "stalled",
                    )
                if guard:
                    pts = self.points(t)
                    if pts is None and t - t_begin < SCAN_WAIT_S:
                        self.halt()  # at rest until both lidars have been heard
                        best_t = t
                        continue
                    if pts is None:
                        return Outcome(False, self.scans_missing(t), "failed")
                    d = blocked(pts, vx, wz, p)
                    if d is not None:
                        if vx != 0:
                            where = "ahead" if vx > 0 else "behind"
                            rule = "within the clearance plus the braking distance"
                        else:
                            where, rule = "from the base", "inside the circle the turn sweeps"
                        return Outcome(
                            False,
                            f"stopped: an obstacle {d:.2f} m {where} ({rule}; ctrl_pose keeps "
                            f"{p.clearance:g} m in the direction of motion)",
                            "blocked",
                        )
                try:
                    self.drive(vx, wz)
                except CommandError as e:
                    return Outcome(False, refusal(e), "failed")
        return Outcome(True)


def refusal(e: CommandError) -> str:
    """Why the base refused the navigation's own twist, for the goal's ``reason``: the
    refusal names /control/cmd_vel, a command the client never sent, so only what
    stopped the robot (a protective stop, a motor drop-out) is kept."""
    _, sep, why = e.rule.partition(" refused: ")
    return f"the base stopped: {why}" if sep else e.rule
