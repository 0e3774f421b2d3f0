"""Docking: ``/save_charging_pose`` and ``/auto_charing`` (alias ``/auto_charging``),
the ``docking`` node of AUTONOMOUS mode (rulings 11, 18).

``/save_charging_pose`` stores the localized pose as the loaded map's charging pose
(:mod:`.charging_pose`) when the front lidar sees the dock (:mod:`.dock_finder`)
0.7-1.0 m in front of the robot (from the lidar to the face's centre, within 15 degrees
of straight ahead), with the base at rest; otherwise ``success = false`` and the
distance and bearing seen. The reply's ``message`` carries the pose saved (ruling 10).

``/auto_charing`` ``{force}``:

1. no charging pose on the loaded map: the goal is refused (field ``charging_pose``),
   nothing moves; already charging and ``force = false``: it succeeds at once;
   already charging and ``force = true``: it drives off the dock first (ruling 18);
2. the navigator drives to the charging pose (``Navigator.go_to``, source
   ``auto_charing``: planned, avoiding what the lidars see);
3. ``docking`` on ``_gateway/navigation``: the dock is found in the front scan, the
   base goes to a pre-dock pose PREDOCK m out on the face's normal and turns round
   there (its charging contacts are on its back: its hands reach out ahead of the base
   and would meet the wall behind the dock), finds the dock again in the rear scan
   (closer: finer) and backs straight onto its centre, slowly, until the charging
   contacts touch (the robot's charging signal: in the sim ``_sim/charging``,
   docs/navigation.md); it stops there.

Feedback ``state`` is "running", then "succeeded" or "failed" (ruling 18); the result
``{result, message}`` says what happened. A cancel stops the base at once (a zero twist
that moment; the base brakes within its limits) and ends the goal CANCELED; a client's
cmd_vel, a newer goal or leaving AUTONOMOUS cancel it too (ruling 16).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any, Final

import msgspec
import numpy as np

from gateway.provider import GoalHandle, Hub, Provider
from schemas import (
    AutoCharging_Feedback,
    AutoCharging_Result,
    CommandError,
    Empty_Response,
    Header,
    Point,
    Pose,
    PoseStamped,
    Quaternion,
)

from .base_driver import BaseDriver
from .charging_pose import ChargingPose, ChargingPoses
from .dock_finder import Dock, find_dock
from .relative_motion import HALF_LENGTH, MotionParams, line, steps_to
from .scan import MOUNTS
from .se2 import Pose2, compose, relative, transform
from .stack import NavError, NavStack

log = logging.getLogger("robot_gateway.navstack")

SAVE: Final = "/save_charging_pose"
DOCK: Final = "/auto_charing"
NODE: Final = "docking"
CHARGING: Final = "/_sim/charging"
FRONT: Final = MOUNTS["laser_forward_link"]
REAR: Final = MOUNTS["laser_back_link"]
#: where the charging pose may be: the dock's face this far from the front lidar (m)
SAVE_RANGE: Final = (0.7, 1.0)
SAVE_BEARING: Final = math.radians(15.0)
AT_REST: Final = (0.01, 0.02)  # m/s, rad/s: the base is at rest below these
REST_WAIT_S: Final = 1.5  # robot s a save waits for the base to come to rest
#: the pre-dock pose: the base's front face this far from the dock's face (m)
PREDOCK: Final = 0.3
#: the final approach aims this far into the face (m): the pads (2 cm proud together)
#: touch well before; the bodies would meet only if they did not
PUSH: Final = 0.01
BACKOFF: Final = 0.35  # m off the dock (forwards) before docking again (force)
CHARGING_MAX_AGE_S: Final = 0.5  # robot seconds
SETTLE_S: Final = 0.3  # the contacts must stay touching this long (robot seconds)
#: the docking's own motions: short, slow, towards the dock it sees (no guard: the dock
#: is the thing ahead)
ALIGN: Final = MotionParams(max_speed=0.2, max_turn=0.7)
APPROACH: Final = MotionParams(
    max_speed=0.1, accel=0.2, gain=3.0, creep_speed=0.02, max_turn=0.2, line_max_turn=0.1
)


def _stamped(pose: Pose2, stamp: Any) -> PoseStamped:
    x, y, yaw = pose
    return PoseStamped(
        header=Header(stamp=stamp, frame_id="map"),
        pose=Pose(
            position=Point(x=x, y=y),
            orientation=Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
        ),
    )


class DockingError(Exception):
    """Docking cannot go on; the message says why."""


class Docking(Provider):
    """``/save_charging_pose`` and ``/auto_charing`` (see the module)."""

    provides = frozenset({SAVE, DOCK})

    def __init__(self, stack: NavStack, driver: BaseDriver, nav: Any) -> None:
        self.stack = stack
        self.driver = driver
        self.nav = nav
        self.poses = ChargingPoses(stack.store.folder)
        self._charging: Any = None
        self._lock = threading.Lock()
        self._current: threading.Event | None = None  # the running docking's cancel
        stack.extra_nodes[NODE] = (self._start_node, self._stop_node)

    def start(self, hub: Hub) -> None:
        super().start(hub)
        self.driver.start(hub)
        hub.tap(CHARGING, self._on_charging)

    def _on_charging(self, msg: Any) -> None:  # on the loop's thread
        self._charging = msg

    def available(self, name: str) -> bool:
        return NODE in self.stack.running

    def _start_node(self, mode: str) -> str:
        return "started docking (/save_charging_pose, /auto_charing)"

    def _stop_node(self, mode: str) -> str:
        with self._lock:
            cur = self._current
        if cur is not None and not cur.is_set():
            cur.set()
            self.driver.halt()
            return "stopped docking; the running auto charging was canceled"
        return "stopped docking"

    # --- what the robot knows --------------------------------------------------------

    def charging(self) -> bool:
        """Whether the charging contacts touch the dock's now (the robot's signal)."""
        m, odom = self._charging, self.driver.odometry()
        if m is None or odom is None:
            return False
        t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        return bool(m.charging) and odom[0] - t <= CHARGING_MAX_AGE_S

    def charging_pose(self) -> ChargingPose | None:
        st = self.stack
        if st.loaded is None or st.loaded_grid is None:
            return None
        return self.poses.load(st.loaded, st.loaded_grid)

    def see_dock(
        self, expected: tuple[float, float] | None = None, which: str = "front", scans: int = 3
    ) -> Dock | None:
        """The dock in the next ``scans`` scans of the ``front`` or ``rear`` lidar (the
        first one that has it), in ``base_footprint``."""
        mount = FRONT if which == "front" else REAR
        m = self.driver.raw_scan(which)
        after = m.header.stamp if m is not None else None
        for _ in range(scans):
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                m = self.driver.raw_scan(which)
                if m is not None and m.header.stamp != after:
                    break
                time.sleep(0.005)
            if m is None or m.header.stamp == after:
                return None
            after = m.header.stamp
            angles = m.angle_min + m.angle_increment * np.arange(len(m.ranges))
            dock = find_dock(np.asarray(m.ranges, np.float64), angles, mount, expected)
            if dock is not None:
                return dock
        return None

    # --- /save_charging_pose ---------------------------------------------------------

    def call(self, name: str, request: Any) -> msgspec.Struct:
        if name != SAVE:
            return super().call(name, request)
        self.stack.require(NODE, name)
        try:
            text = self._save()
        except DockingError as e:
            return Empty_Response(success=False, message=str(e))
        return Empty_Response(success=True, message=text)

    def _save(self) -> str:
        st = self.stack
        if not st.localizing or st.loaded is None or st.loaded_grid is None:
            raise DockingError(
                "not saved: localization is not running (load a map and start_localization)"
            )
        if not self._at_rest(REST_WAIT_S):
            raise DockingError("not saved: the base is moving; save the charging pose at rest")
        dock = self.see_dock()
        pose = st.current_pose()
        if pose is None:
            raise DockingError("not saved: the robot is not localized yet")
        if dock is None:
            raise DockingError(
                "not saved: no dock in the front scan (a 0.5 m wide face standing out, "
                "within 3 m); the charging pose is 0.7-1.0 m in front of the dock"
            )
        dist = dock.distance_from(FRONT[:2])
        bearing = math.atan2(dock.centre[1], dock.centre[0] - FRONT[0])
        lo, hi = SAVE_RANGE
        if not lo <= dist <= hi:
            move = f"{dist - hi:.2f} m closer" if dist > hi else f"{lo - dist:.2f} m back"
            raise DockingError(
                f"not saved: the dock is {dist:.2f} m in front of the robot (seen by the front "
                f"lidar, {math.degrees(bearing):.0f} deg off straight ahead); the charging pose "
                f"is {lo:g}-{hi:g} m in front of it: move {move}"
            )
        if abs(bearing) > SAVE_BEARING:
            side = "left" if bearing > 0 else "right"
            raise DockingError(
                f"not saved: the dock is {dist:.2f} m away but {abs(math.degrees(bearing)):.0f} "
                f"deg to the {side}; face it (within {math.degrees(SAVE_BEARING):.0f} deg)"
            )
        cx, cy = transform(pose, np.array([dock.centre]))[0]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        nx, ny = dock.normal
        cp = ChargingPose(
            st.loaded,
            pose,
            (float(cx), float(cy), c * nx - s * ny, s * nx + c * ny),
            self.hub.now().sec + 1e-9 * self.hub.now().nanosec,
        )
        path = self.poses.save(st.loaded_grid, cp)
        return (
            f"saved the charging pose {cp.describe()}, the dock {dist:.2f} m in front of the "
            f"robot, to {path}"
        )

    # --- /auto_charing -------------------------------------------------------------------

    def accept(self, name: str, goal: Any) -> None:
        self.stack.require(NODE, name)
        if self.charging_pose() is None:
            where = f"map {self.stack.loaded!r}" if self.stack.loaded else "no map loaded"
            raise CommandError(
                "not_ready",
                f"no charging pose is saved ({where}): drive the robot 0.7-1.0 m in front of "
                "the dock, facing it, and call /save_charging_pose",
                "charging_pose",
            )

    def execute(self, name: str, goal: GoalHandle) -> msgspec.Struct:
        cancel = threading.Event()
        with self._lock:
            old, self._current = self._current, cancel
        if old is not None:
            old.set()  # a newer auto charging goal replaces the running one
        goal.publish_feedback(AutoCharging_Feedback(state="running"))
        done = threading.Event()
        watcher = threading.Thread(
            target=self._watch, args=(goal, cancel, done), name="docking-cancel", daemon=True
        )
        watcher.start()
        t0 = time.monotonic()
        try:
            text = self._dock(bool(goal.goal.force), cancel)
        except DockingError as e:
            done.set()
            goal.publish_feedback(AutoCharging_Feedback(state="failed"))
            res = AutoCharging_Result(result=False, message=str(e))
            if goal.cancel_requested:
                return goal.canceled(AutoCharging_Result(result=False, message="canceled"))
            return goal.abort(res)
        finally:
            done.set()
            with self._lock:
                if self._current is cancel:
                    self._current = None
        goal.publish_feedback(AutoCharging_Feedback(state="succeeded"))
        log.info("auto charging: %s (%.1f s)", text, time.monotonic() - t0)
        return AutoCharging_Result(result=True, message=text)

    def _watch(self, goal: GoalHandle, cancel: threading.Event, done: threading.Event) -> None:
        """Stops the base the moment a cancel is asked for."""
        while not done.is_set():
            if goal.wait_cancel(0.02):
                cancel.set()
                self.driver.halt()
                self.nav.cancel("auto charging canceled")
                return

    def _dock(self, force: bool, cancel: threading.Event) -> str:
        status = self.nav.status
        cp = self.charging_pose()
        if cp is None or status is None:
            raise DockingError("no charging pose is saved on the loaded map")
        if self.charging() and not force:
            gid = status.begin("auto_charing", _stamped(cp.pose, self.hub.now()), "docking")
            status.finish(gid, "reached", "already on the dock and charging")
            return "already on the dock and charging (force = true docks again)"
        if self.charging():  # force: off the dock first
            odom = self.driver.odometry()
            if odom is None:
                raise DockingError("no odometry from the base")
            # the robot's back is on the dock: off it forwards, guarded by the front scan
            off = compose(odom[1], (BACKOFF, 0.0, 0.0))
            out = self.driver.run([line(odom[1][:2], off[:2])], cancel, ALIGN)
            if not out.ok:
                raise DockingError(
                    "canceled" if cancel.is_set() else f"driving off the dock: {out.reason}"
                )
        gid = self._navigate(cp, cancel)
        # from here the goal is docking's: a cancel through the status (a client's
        # cmd_vel, a newer goal, a mode change) reaches this run
        status.take_over(gid, lambda _reason: cancel.set())
        try:
            return self._approach(gid, cp, cancel)
        except DockingError as e:
            status.finish(gid, "canceled" if cancel.is_set() else "failed", str(e))
            raise

    def _navigate(self, cp: ChargingPose, cancel: threading.Event) -> int:
        ended = threading.Event()
        how: list[tuple[str, str]] = []

        def on_done(_gid: int, state: str, reason: str) -> None:
            how.append((state, reason))
            ended.set()

        try:
            gid: int = self.nav.go_to(cp.pose, source="auto_charing", finish=False, on_done=on_done)
        except NavError as e:
            raise DockingError(f"cannot drive to the charging pose: {e}") from e
        while not ended.wait(0.02):
            if cancel.is_set():
                self.nav.cancel("auto charging canceled")
        state, reason = how[0]
        if state != "reached":
            raise DockingError(f"driving to the charging pose {state}: {reason}")
        return gid

    def _approach(self, gid: int, cp: ChargingPose, cancel: threading.Event) -> str:
        status = self.nav.status

        def gone() -> bool:  # canceled through the status (a client's cmd_vel, a mode change)
            if not status.running(gid):
                cancel.set()
            return cancel.is_set()

        status.update(gid, "docking", reason="looking for the dock")
        odom = self.driver.odometry()
        pose = self.stack.current_pose()
        if odom is None:
            raise DockingError("no odometry from the base")
        expected = None
        if pose is not None:  # where the dock was when the pose was saved, seen from here
            e = relative(pose, (cp.dock[0], cp.dock[1], 0.0))
            expected = (e[0], e[1])
        dock = self.see_dock(expected)
        if dock is None:
            raise DockingError("the dock is not in the front scan at the charging pose")
        status.update(gid, "docking", reason="turning round at the dock")
        # the pre-dock pose: PREDOCK m out on the face's normal, the back to the dock
        rel = dock.docked_pose(HALF_LENGTH + PREDOCK, backwards=True)
        out = self.driver.run(steps_to(odom[1], rel, ALIGN), cancel, ALIGN, guard=False)
        if not out.ok or gone():
            raise DockingError("canceled" if cancel.is_set() else f"turning round: {out.reason}")
        seen = self.see_dock((-(HALF_LENGTH + PREDOCK), 0.0), which="rear")
        dock = seen or dock_moved(dock, odom, self.driver)
        if dock is None:
            raise DockingError("lost the dock from the pre-dock pose")
        status.update(gid, "docking", distance_remaining=PREDOCK, reason="backing onto the dock")
        odom = self.driver.odometry()
        assert odom is not None
        rel = dock.docked_pose(HALF_LENGTH - PUSH, backwards=True)
        # straight back onto the face's centre; no final turn: the contacts stop it
        out = self.driver.run(
            steps_to(odom[1], rel, APPROACH, final_turn=False),
            cancel,
            APPROACH,
            guard=False,
            until=lambda: self.charging() or gone(),
            on_tick=lambda _s, m: status.update(gid, distance_remaining=max(0.0, m - PUSH)),
        )
        if cancel.is_set() or gone():
            raise DockingError("canceled")
        if not (out.why == "until" and self._settled()):
            raise DockingError(
                f"the charging contacts do not touch ({out.reason or 'the approach ended'})"
            )
        status.finish(gid, "reached", "docked: the charging contacts touch")
        return f"docked at the charging contacts ({cp.describe()} was the charging pose)"

    def _at_rest(self, within: float) -> bool:
        """Whether the base is at rest by odometry, waiting up to ``within`` robot s."""
        odom = self.driver.odometry()
        t0 = t = odom[0] if odom is not None else 0.0
        while True:
            v, w = self.driver.speed()
            if v <= AT_REST[0] and w <= AT_REST[1]:
                return True
            if t - t0 > within:
                return False
            try:
                t, _ = self.driver.wait_odometry(t)
            except TimeoutError:
                return False

    def _settled(self) -> bool:
        """The contacts still touch SETTLE_S of robot time after the base stopped."""
        odom = self.driver.odometry()
        if odom is None:
            return False
        t0 = odom[0]
        t = t0
        while t - t0 < SETTLE_S:
            try:
                t, _ = self.driver.wait_odometry(t)
            except TimeoutError:
                return False
            if not self.charging():
                return False
        return True


def dock_moved(dock: Dock, odom: tuple[float, Pose2], driver: BaseDriver) -> Dock | None:
    """The dock seen before the base moved, carried into the base's frame now by
    odometry (when a fresh look does not find it)."""
    now = driver.odometry()
    if now is None:
        return None
    moved = relative(now[1], odom[1])  # the old base frame, seen from the new one
    (cx, cy), (nx, ny) = dock.centre, dock.normal
    c = compose(moved, (cx, cy, 0.0))
    r = moved[2]
    return Dock(
        (c[0], c[1]),
        (math.cos(r) * nx - math.sin(r) * ny, math.sin(r) * nx + math.cos(r) * ny),
        dock.width,
        dock.rms,
    )
