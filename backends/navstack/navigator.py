"""``/control/nav2_pose`` and the navigator API: goals in ``map``, driven on the base.

:class:`Navigator` is the provider of ``/control/nav2_pose`` and the host of the
``navigation`` node (AUTONOMOUS mode, ruling 11). The planning and the control run in
the estimators' process (:mod:`.nav_engine`); here a goal is checked, handed over, and
what comes back is applied: each tick's (vx, wz) goes to the base through the backend's
own command interface (``Backend.on_command``, not over Zenoh, so it is never taken for
a client's command), each state to ``_gateway/navigation`` through one shared
:class:`~.goal_status.GoalStatus`, each new path to ``_gateway/navigation/path``.

A newer goal, from any source, replaces the running one (it ends ``canceled``); a
``/control/cmd_vel`` or ``/control/omni_chassis`` command from a client cancels it
(ruling 16), and so does leaving AUTONOMOUS. Other providers in the same process (auto
charging) drive through :meth:`Navigator.go_to` and :meth:`Navigator.cancel`, and may
report their own phases through :attr:`Navigator.status`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, Final

from gateway.provider import Hub, Provider
from schemas import (
    NAV_TERMINAL,
    CommandError,
    Header,
    NavigationStatus,
    Path,
    Point,
    Pose,
    PoseStamped,
    Quaternion,
    Time,
    Twist,
    Vector3,
)

from .base_driver import refusal
from .goal_status import PATH, STATUS, GoalStatus
from .se2 import Pose2, yaw_of_quaternion
from .stack import NavError, NavStack
from .worker import EngineError

log = logging.getLogger("robot_gateway.navstack")

GOAL: Final = "/control/nav2_pose"
NODE: Final = "navigation"
BASE_COMMANDS: Final = ("/control/cmd_vel", "/control/omni_chassis")
#: the robot's seconds a control tick's twist is driven at most: when the estimators'
#: process is late with the next one (a loaded machine starves it for 0.1-0.6 s), the
#: base is told to stop, as a base's cmd_vel timeout does, rather than turn or roll on
#: past the heading or the corner the twist was meant for (docs/navigation.md, "Under
#: load"); three control periods
HOLD_S: Final = 0.12
#: the robot's seconds between publications of the running goal's path: it is sent when
#: (re)planned and again at this period while the goal runs, as Nav2's planner server
#: publishes ``/plan`` at each replanning: a view opened during a goal draws it, and one
#: publication dropped on a congested link (the state class drops, docs/wire.md) is
#: not the last word
PATH_PERIOD_S: Final = 1.0
#: lockstep on an unpaced simulator (``speed=0``): when the running goal's newest twist
#: is this many of the robot's seconds old, the 1 kHz loop waits for the next control
#: tick before it steps (as PX4's SITL lockstep waits for its controller), so that the
#: robot's time does not run ahead of a starved estimators' process; the goal then
#: drives as on a quiet machine. Below HOLD_S: the hold is for a loop that cannot wait
LOCKSTEP_S: Final = 0.06
#: wall seconds the loop waits for a tick at most; then it runs on until the next tick
#: (a process stopped for good: the hold stops the base, the goal fails in its time)
LOCKSTEP_WAIT_S: Final = 1.0
#: on_done(goal_id, state, reason): state "reached", "failed" or "canceled"
OnDone = Callable[[int, str, str], None]


def _yaw_q(yaw: float) -> Quaternion:
    return Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def pose_stamped(pose: Pose2, stamp: Time | None = None) -> PoseStamped:
    return PoseStamped(
        header=Header(stamp=stamp or Time(), frame_id="map"),
        pose=Pose(position=Point(x=pose[0], y=pose[1]), orientation=_yaw_q(pose[2])),
    )


def planar(p: Pose) -> Pose2:
    q = p.orientation
    n = math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2) or 1.0
    return (p.position.x, p.position.y, yaw_of_quaternion(q.x / n, q.y / n, q.z / n, q.w / n))


class _Active:
    def __init__(self, goal_id: int, on_done: OnDone | None, finish: bool) -> None:
        self.goal_id = goal_id
        self.on_done = on_done
        self.finish = finish


class Navigator(Provider):
    """Goals in ``map`` for the base (see the module). ``base`` is the backend whose
    ``on_command`` drives the robot."""

    provides = frozenset({GOAL})
    extra_topics = ((STATUS, "state"), (PATH, "state"))

    def __init__(self, stack: NavStack, base: Provider | None) -> None:
        self.stack = stack
        self.base = base
        self.status: GoalStatus | None = None
        self._active: _Active | None = None
        self._lock = threading.Lock()
        #: the newest nav2_pose goal not planned yet: (goal id, target, grid); a newer one
        #: replaces it (coalescing), the planner thread takes it
        self._pending: tuple[int, Pose2, Any] | None = None
        self._wake = threading.Condition(self._lock)
        self._plan_lock = threading.Lock()  # one plan at a time, in the order begun
        self._stopping = False
        self._planner: threading.Thread | None = None
        #: the robot's time (s) of each control command applied (benchmarks, tests)
        self.cmd_times: deque[float] = deque(maxlen=5000)
        #: the robot's time of the running goal's newest twist (None: no goal drives),
        #: and whether the hold has stopped the base since (HOLD_S)
        self._cmd_t: float | None = None
        self._held = False
        self._hold_seq = 0
        #: the robot's time (s) of each hold (tests, docs/navigation.md)
        self.holds: deque[float] = deque(maxlen=1000)
        self._hold_wake = threading.Condition()
        self._holder: threading.Thread | None = None
        #: the running goal's newest path and the robot's time it was last published
        self._path: tuple[int, Path] | None = None
        self._path_t = -math.inf
        #: ticks applied (the lockstep waits for the next), and the one it gave up on
        self._ticks = 0
        self._gave_up = -1
        self._tick_wake = threading.Condition()
        #: the robot's time (s) of each lockstep wait that gave up (tests, benchmarks)
        self.lockstep_timeouts: deque[float] = deque(maxlen=1000)
        stack.extra_nodes[NODE] = (self._start_node, self._stop_node)
        stack.on_nav = self._on_nav

    # --- life -------------------------------------------------------------------------

    def start(self, hub: Hub) -> None:
        super().start(hub)
        self.status = GoalStatus(hub)
        self.status.start()
        for name in BASE_COMMANDS:
            hub.tap(name, self._client_drives(name))
        self._planner = threading.Thread(target=self._plan_pending, name="nav-plan", daemon=True)
        self._planner.start()
        hub.tap("/feedback/odom", self._on_odom)
        self._holder = threading.Thread(target=self._hold_base, name="nav-hold", daemon=True)
        self._holder.start()
        on_cycle = getattr(self.base, "on_cycle", None)
        if on_cycle is not None and getattr(self.base, "speed", None) == 0:
            on_cycle(self._lockstep)  # unpaced: the robot's time may wait for the ticks

    def stop(self) -> None:
        with self._wake:
            self._stopping = True
            self._pending = None
            self._wake.notify_all()
        with self._hold_wake:
            self._hold_wake.notify_all()
        with self._tick_wake:
            self._tick_wake.notify_all()
        if self._planner is not None:
            self._planner.join(timeout=3)
        if self._holder is not None:
            self._holder.join(timeout=3)
        if self.status is not None:
            self.status.stop()

    def available(self, name: str) -> bool:
        return NODE in self.stack.running

    def _start_node(self, mode: str) -> str:
        return "started navigation (/control/nav2_pose)"

    def _stop_node(self, mode: str) -> str:
        gid = self.cancel(f"navigation stopped (the mode changed to {mode})")
        return "stopped navigation" + (f"; goal {gid} canceled" if gid else "")

    # --- the topic --------------------------------------------------------------------

    def on_command(self, name: str, msg: Any) -> None:
        if name != GOAL:
            super().on_command(name, msg)
            return
        self.stack.require(NODE, name)
        try:
            self.go_to(msg, source="nav2_pose", wait=False)
        except NavError as e:
            raise CommandError("not_ready", str(e)) from e

    # --- the API ----------------------------------------------------------------------

    def go_to(
        self,
        pose: Pose2 | Pose | PoseStamped,
        source: str = "nav2_pose",
        goal_stamp: Time | None = None,
        on_done: OnDone | None = None,
        finish: bool = True,
        wait: bool = True,
    ) -> int:
        """Drive the base to ``pose`` in ``map``: a planned path around the map's and
        the lidars' obstacles, a final turn to its yaw. Returns the goal's id.

        ``pose`` is ``(x, y, yaw)``, a Pose or a PoseStamped (whose stamp is the
        ``goal_stamp`` unless one is given). ``source`` is what
        ``_gateway/navigation`` names (``nav2_pose``, ``ctrl_pose``, ``auto_charing``).
        A goal already running, whatever its source, ends ``canceled`` first. The
        status is published as the goal runs; ``on_done(goal_id, state, reason)`` is
        called once when it ends: ``reached``, ``failed`` (no path, blocked after the
        recoveries, no progress: ``reason`` says which) or ``canceled`` (by a newer
        goal, :meth:`cancel`, a client's cmd_vel, a mode change). With ``finish=False``
        reaching the pose calls ``on_done(goal_id, "reached", "")`` but leaves the goal
        running (state ``driving``), for a caller that goes on with it (docking) and
        ends it with ``status.finish(goal_id, ...)`` (``status.take_over(goal_id,
        on_cancel)`` first, so a cancel then reaches the caller). ``on_done`` runs on a
        thread of its own (it may call ``go_to`` again).

        ``wait=False`` (``/control/nav2_pose``, on Zenoh's callback thread) begins the
        goal and returns; the planner thread plans it. Goals are coalesced: a goal
        begun before the one before it was planned replaces it, so only the newest
        pending goal is planned and the replaced one ends ``canceled`` ("replaced by
        goal N") without being planned; a client's cmd_vel stop or a mode change
        cancels the goal, and with it anything pending. A flood of goals costs a
        status message each, never a queue of plans.

        Raises :class:`~.stack.NavError` (nothing starts) when navigation does not run
        (a mode other than AUTONOMOUS) or the robot is not localized. A goal it cannot
        plan for (outside the map, in an obstacle, enclosed) is not raised: it ends
        ``failed`` with the reason before this returns.
        """
        status = self.status
        if status is None:
            raise NavError("the navigator has not started")
        if NODE not in self.stack.running:
            raise NavError("navigation is not running: it runs in AUTONOMOUS mode")
        grid = self.stack.loaded_grid
        if not self.stack.localizing or grid is None:
            raise NavError("localization is not running: start it with start_localization")
        if isinstance(pose, PoseStamped):
            goal = pose if goal_stamp is None else pose_stamped(planar(pose.pose), goal_stamp)
            target = planar(pose.pose)
        elif isinstance(pose, Pose):
            target = planar(pose)
            goal = pose_stamped(target, goal_stamp)
        else:
            target = (float(pose[0]), float(pose[1]), float(pose[2]))
            goal = pose_stamped(target, goal_stamp)
        gid = status.begin(source, goal, "planning", on_cancel=self._on_cancel)
        with self._wake:
            self._active = _Active(gid, on_done, finish)
            if not wait:
                self._pending = (gid, target, grid)
                self._wake.notify_all()
                return gid
            self._pending = None  # replaced by this goal (it ended canceled in begin)
        self._plan(gid, target, grid)
        return gid

    def _plan(self, gid: int, target: Pose2, grid: Any) -> None:
        """Plan goal ``gid`` and set it driving, unless it ended meanwhile."""
        status = self.status
        assert status is not None
        with self._plan_lock:
            a = self._active
            if a is None or a.goal_id != gid or not status.running(gid):
                return  # replaced or canceled before its turn: never planned
            try:
                path = self.stack._engine().call(
                    "nav_goal", gid, target, grid, (self.stack.loaded, id(grid)), timeout=10.0
                )
            except (EngineError, NavError) as e:
                self._end(gid, "failed", str(e).removeprefix("PlanError: "))
                return
        if status.running(gid):  # not replaced while it was planned
            self._publish_path(gid, [(float(x), float(y)) for x, y in path])
            status.update(gid, "driving")

    def _plan_pending(self) -> None:
        """The planner thread: plans the newest pending nav2_pose goal, one at a time."""
        while True:
            with self._wake:
                while self._pending is None and not self._stopping:
                    self._wake.wait()
                if self._stopping:
                    return
                job, self._pending = self._pending, None
            assert job is not None
            try:
                self._plan(*job)
            except Exception:
                log.exception("planning goal %d failed", job[0])

    def cancel(self, reason: str = "canceled") -> int | None:
        """Cancel the running goal, whatever its source: the base stops (within its
        acceleration limits), the goal ends ``canceled`` with ``reason``. Returns its
        id, None when no goal ran."""
        return self.status.cancel(reason) if self.status is not None else None

    def hold(self, why: str) -> None:
        """The whole robot holds (a stop-on-loss client vanished): the running goal,
        whatever its source, ends ``canceled`` with ``why`` and the base stops."""
        self.cancel(why)

    def wait(self, goal_id: int, timeout: float) -> NavigationStatus | None:
        """Block until goal ``goal_id`` ends (or is replaced): its last status, None when
        ``timeout`` s passed first."""
        assert self.status is not None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            s = self.status.current
            if s.goal_id != goal_id or s.state in NAV_TERMINAL:
                return s
            time.sleep(0.02)
        return None

    # --- what comes back --------------------------------------------------------------

    def _on_cancel(self, reason: str) -> None:
        with self._lock:
            a, self._active = self._active, None
            self._pending = None  # a stop or a mode change drops what waits to be planned
            self._cmd_t = None
        if a is None:
            return
        eng = self.stack.engine
        if eng is not None:  # fire and forget: the reply (id 0) is dropped
            eng.send("call", 0, "nav_cancel", (a.goal_id,))
        if not reason.startswith("a client's"):
            self._drive(0.0, 0.0)  # a client's own command takes over instead
        self._done(a, "canceled", reason)

    def _end(self, gid: int, state: str, reason: str) -> None:
        with self._lock:
            a = self._active
            if a is None or a.goal_id != gid:
                return
            self._active = None
            self._cmd_t = None
            self._path = None
        with self._tick_wake:  # a lockstep waiting for this goal's next tick goes on
            self._tick_wake.notify_all()
        self._drive(0.0, 0.0)
        if self.status is not None and (a.finish or state != "reached"):
            self.status.finish(gid, state, reason)
        self._done(a, state, reason)

    @staticmethod
    def _done(a: _Active, state: str, reason: str) -> None:
        """``on_done`` on a thread of its own: it may call :meth:`go_to` (which waits for
        the process's reply on the thread that ends goals) or block."""
        if a.on_done is not None:
            threading.Thread(
                target=a.on_done, args=(a.goal_id, state, reason), name="nav-done", daemon=True
            ).start()

    def _on_nav(self, m: tuple[Any, ...]) -> None:
        kind, gid = m[0], m[1]
        a = self._active
        if a is None or a.goal_id != gid or self.status is None:
            return
        if kind == "nav_tick":
            _, _, vx, wz, state, dist, reason = m
            if state in NAV_TERMINAL:
                self._end(gid, state, reason)
                return
            t = self.hub.now()
            now = t.sec + 1e-9 * t.nanosec
            self.cmd_times.append(now)
            self._cmd_t, self._held = now, False
            self._drive(vx, wz)
            with self._tick_wake:
                self._ticks += 1
                self._tick_wake.notify_all()
            self.status.update(gid, state, dist, reason)
            p = self._path
            if p is not None and p[0] == gid and now - self._path_t >= PATH_PERIOD_S:
                self._path_t = now
                self.hub.publish(PATH, p[1])
        elif kind == "nav_path":
            self._publish_path(gid, m[2])

    def _on_odom(self, msg: Any) -> None:  # on the loop's thread: keep it short
        t_cmd = self._cmd_t
        if t_cmd is None or self._held:
            return
        st = msg.header.stamp
        if st.sec + 1e-9 * st.nanosec - t_cmd > HOLD_S:
            self._held = True
            self._hold_seq += 1
            with self._hold_wake:
                self._hold_wake.notify_all()

    def _lockstep(self, plant: Any) -> None:
        """On the loop's thread, before each step of an unpaced simulator: wait for the
        next tick while the newest twist is LOCKSTEP_S old (a few attribute reads per
        cycle otherwise)."""
        t_cmd = self._cmd_t
        if t_cmd is None or self._held or plant.time - t_cmd <= LOCKSTEP_S:
            return
        seen = self._ticks
        if seen == self._gave_up:
            return
        with self._tick_wake:
            got = self._tick_wake.wait_for(
                lambda: self._ticks != seen or self._stopping or self._cmd_t is None,
                timeout=LOCKSTEP_WAIT_S,
            )
        if not got:
            self._gave_up = seen
            self.lockstep_timeouts.append(plant.time)

    def _hold_base(self) -> None:
        """The hold's thread: stops the base once a tick's twist has run HOLD_S of the
        robot's time with no newer one (off the loop's thread, as every drive is)."""
        seen = 0
        while True:
            with self._hold_wake:
                if not self._stopping and self._hold_seq == seen:
                    self._hold_wake.wait(timeout=1.0)
            if self._stopping:
                return
            if self._hold_seq == seen:
                continue
            seen = self._hold_seq
            if self._held and self._active is not None and self._cmd_t is not None:
                t = self.hub.now()
                self.holds.append(t.sec + 1e-9 * t.nanosec)
                self._drive(0.0, 0.0)

    def _drive(self, vx: float, wz: float) -> None:
        if self.base is None:
            return
        try:
            self.base.on_command(
                "/control/cmd_vel", Twist(linear=Vector3(x=vx), angular=Vector3(z=wz))
            )
        except CommandError as e:  # a protective stop: the goal cannot go on
            a = self._active
            if a is not None:
                self._end(a.goal_id, "failed", refusal(e))

    def _publish_path(self, gid: int, pts: Sequence[Sequence[float]]) -> None:
        stamp = self.hub.now()
        poses = []
        for i, (x, y) in enumerate(pts):
            j = min(i + 1, len(pts) - 1)
            k = max(j - 1, 0)
            yaw = float(math.atan2(pts[j][1] - pts[k][1], pts[j][0] - pts[k][0]))
            poses.append(pose_stamped((float(x), float(y), yaw), stamp))
        msg = Path(header=Header(stamp=stamp, frame_id="map"), poses=poses)
        self._path, self._path_t = (gid, msg), stamp.sec + 1e-9 * stamp.nanosec
        self.hub.publish(PATH, msg)

    def _client_drives(self, name: str) -> Callable[[Any], None]:
        def tap(msg: Any) -> None:
            if self.status is not None and self.status.running():
                self.status.cancel(f"a client's {name} command took over (ruling 16)")

        return tap
