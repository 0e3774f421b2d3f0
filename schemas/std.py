"""Standard ROS 2 types: builtin_interfaces, std_msgs, std_srvs, rosgraph_msgs.

They keep their ROS field structure exactly (``header.stamp.sec``), as docs/wire.md requires.
"""

from __future__ import annotations

import time as _time

import msgspec

from ._base import Int32, Lenient, Nanosec, Strict, message, service


@message("builtin_interfaces/msg/Time")
class Time(Strict):
    """A point in time: ``sec`` an int32 (negative values included, as in ROS) and
    ``nanosec`` in [0, 1e9)."""

    sec: Int32 = 0
    nanosec: Nanosec = 0

    @classmethod
    def from_seconds(cls, t: float) -> Time:
        # round the whole time once, then split: rounding the fraction alone can give a
        # full second of nanoseconds (2.9999999999 s would become 2 s)
        sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
        return cls(sec=sec, nanosec=nanosec)

    @classmethod
    def now(cls) -> Time:
        ns = _time.time_ns()
        return cls(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def to_seconds(self) -> float:
        return self.sec + self.nanosec * 1e-9


@message("std_msgs/msg/Header")
class Header(Strict):
    """Standard message header: the stamp (backend clock) and the coordinate frame."""

    stamp: Time = msgspec.field(default_factory=Time)
    frame_id: str = ""


@message("std_msgs/msg/String")
class String(Strict):
    data: str = ""


@message("rosgraph_msgs/msg/Clock")
class Clock(Strict):
    """The simulator's clock, published on ``clock``."""

    clock: Time = msgspec.field(default_factory=Time)


class Trigger_Request(Strict):
    """std_srvs/Trigger request: empty (an empty payload is this request)."""


class Trigger_Response(Lenient):
    success: bool = False
    message: str = ""


Trigger = service("std_srvs/srv/Trigger", Trigger_Request, Trigger_Response)


class Empty_Request(Strict):
    """std_srvs/Empty request: empty (an empty payload is this request)."""


class Empty_Response(Lenient):
    """std_srvs/Empty response. On Zenoh it carries ``success`` and ``message`` (ruling 10
    of CATALOG.md: the server adds them where the document's reply has them but the type
    has no error channel); ROS 2 clients see the plain Empty."""

    success: bool = True
    message: str = ""


Empty = service("std_srvs/srv/Empty", Empty_Request, Empty_Response)
