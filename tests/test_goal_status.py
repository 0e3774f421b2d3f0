"""GoalStatus: goal ids, transitions on _gateway/navigation, the 5 Hz beat, the events at
the end, and a newer goal replacing the running one whatever its source."""

from __future__ import annotations

import threading
import time
from typing import Any

import msgspec
import pytest

from backends.navstack.goal_status import END_BEATS, PATH, STATUS, GoalStatus
from schemas import Header, NavigationStatus, PoseStamped, Time


class Recorder:
    """What a provider's hub receives (publications and events), with a clock."""

    def __init__(self) -> None:
        self.published: list[tuple[str, msgspec.Struct]] = []
        self.events: list[tuple[str, str, str, str]] = []
        self.lock = threading.Lock()

    def publish(self, name: str, msg: msgspec.Struct) -> None:
        with self.lock:
            self.published.append((name, msg))

    def report(
        self, name: str, code: str, message: str, field: str = "", level: str = "error"
    ) -> None:
        with self.lock:
            self.events.append((name, code, message, level))

    def now(self) -> Time:
        return Time.now()

    def tap(self, name: str, fn: Any) -> None:
        pass

    def publish_clock(self, t: Time) -> None:
        pass

    def states(self) -> list[tuple[int, str]]:
        with self.lock:
            out: list[tuple[int, str]] = []
            for name, m in self.published:
                assert name == STATUS and isinstance(m, NavigationStatus)
                if not out or out[-1] != (m.goal_id, m.state):
                    out.append((m.goal_id, m.state))
            return out


def goal(x: float, sec: int) -> PoseStamped:
    g = PoseStamped(header=Header(stamp=Time(sec=sec), frame_id="map"))
    g.pose.position.x = x
    return g


def test_transitions_events_and_replacement() -> None:
    hub = Recorder()
    st = GoalStatus(hub, rate_hz=50.0)
    st.start()
    try:
        assert st.current.goal_id == 0 and st.current.state == "idle" and not st.running()
        canceled: list[str] = []
        a = st.begin("nav2_pose", goal(1.0, 7), on_cancel=canceled.append)
        assert a == 1 and st.running(a)
        assert st.update(a, "driving", distance_remaining=2.5)
        deadline = time.monotonic() + 5
        while sum(getattr(m, "distance_remaining", 0) == 2.5 for _, m in hub.published) < 3:
            assert time.monotonic() < deadline, "no 5 Hz beat while the goal runs"
            time.sleep(0.01)
        # a newer goal from another source replaces it: canceled, naming the new id
        b = st.begin("auto_charing", goal(2.0, 8), state="driving")
        assert b == 2 and canceled == ["replaced by goal 2"]
        assert not st.update(a, "recovering") and not st.finish(a, "reached")
        assert st.finish(b, "reached") and not st.running()
        assert st.current.distance_remaining == 0.0
        assert st.current.goal_stamp == Time(sec=8)
        n = len(hub.published)
        # the end is repeated END_BEATS times (a state-class sample may be dropped on
        # the way), then the beat stops
        deadline = time.monotonic() + 5
        while len(hub.published) < n + END_BEATS:
            assert time.monotonic() < deadline, "the end is not repeated"
            time.sleep(0.01)
        time.sleep(0.1)
        assert len(hub.published) == n + END_BEATS, "the beat stops once the end is told"
        assert {(m.goal_id, m.state) for _, m in hub.published[n - 1 :]} == {(2, "reached")}
        c = st.begin("ctrl_pose", goal(0.0, 9), on_cancel=canceled.append)
        took: list[str] = []
        assert st.take_over(c, took.append) and not st.take_over(a, took.append)
        assert st.cancel("a cmd_vel from a client") == c and st.cancel("again") is None
        assert took == ["a cmd_vel from a client"] and canceled == ["replaced by goal 2"]
        assert hub.states() == [
            (1, "planning"),
            (1, "driving"),
            (1, "canceled"),
            (2, "driving"),
            (2, "reached"),
            (3, "planning"),
            (3, "canceled"),
        ]
        assert [(e[0], e[1], e[3]) for e in hub.events] == [
            ("/control/nav2_pose", "goal_canceled", "error"),
            ("/auto_charing", "goal_reached", "info"),
            ("/control/ctrl_pose", "goal_canceled", "error"),
        ]
        assert "replaced by goal 2" in hub.events[0][2]
        assert "a cmd_vel from a client" in hub.events[2][2]
    finally:
        st.stop()


def test_bad_arguments_are_refused() -> None:
    st = GoalStatus(Recorder())
    with pytest.raises(ValueError, match="source must be one of"):
        st.begin("teleop", goal(0, 0))
    with pytest.raises(ValueError, match="not a running navigation state"):
        st.begin("nav2_pose", goal(0, 0), state="reached")
    gid = st.begin("nav2_pose", goal(0, 0))
    with pytest.raises(ValueError, match="not a final navigation state"):
        st.finish(gid, "driving")
    with pytest.raises(ValueError, match="rate_hz"):
        GoalStatus(Recorder(), rate_hz=0)
    assert PATH == "_gateway/navigation/path"
