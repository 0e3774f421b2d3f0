"""What the front gateway knows of the base goals it forwards (``_gateway/navigation``).

``/control/nav2_pose`` and ``/control/ctrl_pose`` are topics in the document: the robot
says nothing on ROS about how such a goal ends. The gateway still reports what it can
tell: the newest goal it forwarded is ``driving`` (5 Hz while it runs); a newer one
replaces it (``canceled``, naming the new goal); when the robot's subscriber leaves the
graph the goal is ``failed`` with the reason and a ``goal_failed`` event. ``reached``
needs the robot's own navigation status, which its ROS interface does not have.
"""

from __future__ import annotations

import threading
import time
from typing import Final

import msgspec

from gateway.provider import Hub
from schemas import PoseStamped
from schemas.navigation import NavigationStatus

TOPIC: Final = "_gateway/navigation"
BASE_GOALS: Final = frozenset({"/control/nav2_pose", "/control/ctrl_pose"})
#: Seconds between two statuses of a running goal (the simulator's 5 Hz).
PERIOD: Final = 0.2


class BaseGoals:
    """The newest base goal sent to the robot through this gateway."""

    def __init__(self, hub: Hub) -> None:
        self.hub = hub
        self.current: NavigationStatus | None = None
        self._next_id = 1
        self._last = 0.0
        self._lock = threading.Lock()

    def sent(self, name: str, goal: msgspec.Struct) -> None:
        pose = msgspec.convert(msgspec.to_builtins(goal), PoseStamped)
        with self._lock:
            gid, self._next_id = self._next_id, self._next_id + 1
            if self.current is not None and self.current.state == "driving":
                self._end(self.current, "canceled", f"replaced by goal {gid}", "goal_canceled")
            self.current = NavigationStatus(
                stamp=self.hub.now(),
                goal_id=gid,
                source=name.rsplit("/", 1)[-1],
                goal_stamp=pose.header.stamp,
                goal=pose,
                state="driving",
            )
            self._publish(self.current)

    def lost(self, name: str, why: str) -> None:
        """The robot's end of ``name`` left the graph: its goal failed."""
        with self._lock:
            cur = self.current
            if cur is not None and cur.state == "driving" and name.endswith(cur.source):
                self._end(cur, "failed", why, "goal_failed")

    def tick(self) -> None:
        with self._lock:
            cur = self.current
            if (
                cur is not None
                and cur.state == "driving"
                and time.monotonic() - self._last >= PERIOD
            ):
                self._publish(cur)

    def _end(self, cur: NavigationStatus, state: str, reason: str, code: str) -> None:
        ended = msgspec.structs.replace(cur, state=state, reason=reason)
        self.current = ended
        self._publish(ended)
        self.hub.report(f"/control/{cur.source}", code, f"goal {cur.goal_id}: {reason}")

    def _publish(self, status: NavigationStatus) -> None:
        self._last = time.monotonic()
        self.hub.publish(TOPIC, msgspec.structs.replace(status, stamp=self.hub.now()))
