"""The base's goals and what became of them: ``_gateway/navigation`` and its events.

One :class:`GoalStatus` per gateway owns every base goal, whatever its source
(``nav2_pose``, ``ctrl_pose`` or ``auto_charing``): it numbers them (``goal_id``, a
counter from 1), keeps the newest one's :class:`~schemas.NavigationStatus`, publishes it
on every change of ``state`` and at 5 Hz while the goal runs, records the end
(``reached``: an ``info`` event; ``failed`` or ``canceled``: an ``error`` event) on
``_gateway/events`` under the goal's endpoint, and lets a newer goal replace the running
one: :meth:`GoalStatus.begin` ends the running goal ``canceled`` ("replaced by goal N"),
calling its ``on_cancel`` first so whatever drives it stops.

>>> status = GoalStatus(hub)                                   # doctest: +SKIP
>>> gid = status.begin("auto_charing", goal, on_cancel=stop_docking)
>>> status.update(gid, "docking", distance_remaining=0.4)
>>> status.finish(gid, "reached")

Every method is thread safe; ``on_cancel`` runs on the canceller's thread, outside the
lock, and must return quickly (set an event, command a stop).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Final

import msgspec

from gateway.provider import Hub
from schemas import NAV_SOURCES, NAV_STATES, NAV_TERMINAL, NavigationStatus, PoseStamped, Time

STATUS: Final = "_gateway/navigation"
PATH: Final = "_gateway/navigation/path"
#: the endpoint each source's events are recorded under
ENDPOINT: Final = {
    "nav2_pose": "/control/nav2_pose",
    "ctrl_pose": "/control/ctrl_pose",
    "auto_charing": "/auto_charing",
}
RATE_HZ: Final = 5.0
#: beats that repeat a goal's end (reached, failed, canceled) after it is published: the
#: state class drops a sample on a congested link rather than delay it, and a client
#: that waits for the end must not miss the only one (1 s at RATE_HZ)
END_BEATS: Final = 5
#: ``_gateway/events`` codes of the three ends
END_CODES: Final = {"reached": "goal_reached", "failed": "goal_failed", "canceled": "goal_canceled"}


class GoalStatus:
    """Goal ids, ``_gateway/navigation`` and the end-of-goal events (see the module).

    ``hub`` publishes and reports (a provider's, after ``start``); :meth:`start` runs the
    5 Hz publisher thread, :meth:`stop` ends it.
    """

    def __init__(self, hub: Hub, rate_hz: float = RATE_HZ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self.hub = hub
        self.period = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._next_id = 1
        self._status = NavigationStatus()
        self._on_cancel: Callable[[str], None] | None = None
        self._end_beats = 0  # beats left that repeat the newest goal's end
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- life -------------------------------------------------------------------------

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="nav-status", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3)

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            with self._lock:
                running = self._status.goal_id and self._status.state not in NAV_TERMINAL
                repeat = not running and self._end_beats > 0
                if repeat:
                    self._end_beats -= 1
                snap = self._stamped() if running or repeat else None
            if snap is not None:
                self._publish(snap)

    # --- reading ----------------------------------------------------------------------

    @property
    def current(self) -> NavigationStatus:
        """The newest goal's status (``goal_id`` 0 and ``idle`` before the first goal)."""
        with self._lock:
            return self._status

    def running(self, goal_id: int | None = None) -> bool:
        """Whether a goal runs (``goal_id``: whether that one is the goal running)."""
        with self._lock:
            s = self._status
            live = s.goal_id != 0 and s.state not in NAV_TERMINAL
            return live and (goal_id is None or s.goal_id == goal_id)

    # --- transitions ------------------------------------------------------------------

    def begin(
        self,
        source: str,
        goal: PoseStamped,
        state: str = "planning",
        on_cancel: Callable[[str], None] | None = None,
        distance_remaining: float = 0.0,
    ) -> int:
        """Start a goal from ``source`` (one of ``NAV_SOURCES``), in ``state``; the running
        goal, if any, ends ``canceled`` ("replaced by goal N") first. Returns the new
        ``goal_id``. ``on_cancel(reason)`` is called when this goal is canceled by
        :meth:`cancel` or replaced (not when it ends by :meth:`finish`)."""
        if source not in NAV_SOURCES:
            raise ValueError(f"source must be one of {', '.join(NAV_SOURCES)}, got {source!r}")
        self._check_state(state, running=True)
        with self._lock:
            gid = self._next_id
            self._next_id += 1
        self.cancel(f"replaced by goal {gid}")
        with self._lock:
            self._status = NavigationStatus(
                goal_id=gid,
                source=source,
                goal_stamp=goal.header.stamp,
                goal=goal,
                state=state,
                distance_remaining=distance_remaining,
            )
            self._on_cancel = on_cancel
            snap = self._stamped()
        self._publish(snap)
        return gid

    def update(
        self,
        goal_id: int,
        state: str | None = None,
        distance_remaining: float | None = None,
        reason: str | None = None,
    ) -> bool:
        """Change the running goal's state, distance or reason (a new ``state`` is
        published at once; the rest goes out with the next 5 Hz message). False, and
        nothing changes, when ``goal_id`` is not the running goal."""
        if state is not None:
            self._check_state(state, running=True)
        with self._lock:
            s = self._status
            if s.goal_id != goal_id or s.state in NAV_TERMINAL:
                return False
            changes: dict[str, object] = {}
            if state is not None and state != s.state:
                changes["state"] = state
            if distance_remaining is not None:
                changes["distance_remaining"] = float(distance_remaining)
            if reason is not None:
                changes["reason"] = reason
            self._status = msgspec.structs.replace(s, **changes)
            snap = self._stamped() if "state" in changes else None
        if snap is not None:
            self._publish(snap)
        return True

    def take_over(self, goal_id: int, on_cancel: Callable[[str], None] | None) -> bool:
        """Give the running goal ``goal_id`` a new ``on_cancel`` (a caller that goes on
        with a goal someone else drove so far: docking after the navigator reached the
        pose). False when it is not the running goal."""
        with self._lock:
            s = self._status
            if s.goal_id != goal_id or s.state in NAV_TERMINAL:
                return False
            self._on_cancel = on_cancel
            return True

    def finish(self, goal_id: int, state: str, reason: str = "") -> bool:
        """End the running goal ``goal_id`` as ``reached``, ``failed`` or ``canceled``:
        publish it and record the event. False when it is not the running goal (it was
        replaced or canceled already)."""
        self._check_state(state, running=False)
        with self._lock:
            s = self._status
            if s.goal_id != goal_id or s.state in NAV_TERMINAL:
                return False
            dist = 0.0 if state == "reached" else s.distance_remaining
            self._status = msgspec.structs.replace(
                s, state=state, reason=reason, distance_remaining=dist
            )
            self._on_cancel = None
            self._end_beats = END_BEATS
            snap = self._stamped()
        self._publish(snap)
        self._event(snap)
        return True

    def cancel(self, reason: str) -> int | None:
        """Cancel the running goal, whatever its source: its ``on_cancel(reason)`` runs,
        then it ends ``canceled`` with ``reason``. Returns its id (None: none ran)."""
        with self._lock:
            s = self._status
            if s.goal_id == 0 or s.state in NAV_TERMINAL:
                return None
            gid, fn = s.goal_id, self._on_cancel
        if fn is not None:
            fn(reason)
        return gid if self.finish(gid, "canceled", reason) else None

    # --- output -----------------------------------------------------------------------

    @staticmethod
    def _check_state(state: str, running: bool) -> None:
        ok = (state in NAV_TERMINAL) != running and state in NAV_STATES and state != "idle"
        if not ok:
            which = "running" if running else "final"
            raise ValueError(f"{state!r} is not a {which} navigation state")

    def _stamped(self) -> NavigationStatus:
        self._status = msgspec.structs.replace(self._status, stamp=self._now())
        return self._status

    def _now(self) -> Time:
        return self.hub.now()

    def _publish(self, s: NavigationStatus) -> None:
        self.hub.publish(STATUS, s)

    def _event(self, s: NavigationStatus) -> None:
        p = s.goal.pose.position
        what = f"goal {s.goal_id} ({s.source}, to ({p.x:.2f}, {p.y:.2f}))"
        text = f"{what} {s.state}" + (f": {s.reason}" if s.reason else "")
        level = "info" if s.state == "reached" else "error"
        self.hub.report(ENDPOINT[s.source], END_CODES[s.state], text, level=level)
