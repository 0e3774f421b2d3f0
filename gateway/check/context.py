"""What every check is given: the SDK's connection, the suite's options, one shared
sample of every topic, the gateway's events, and the raw wire for inputs the SDK would
refuse before sending (bad input is what the refusal checks are about).

Waits are deadlines over polls, never fixed sleeps; where the robot's behaviour is
measured, the time is the robot's own (its stamps), so a loaded machine or a simulator
at ``--speed 5`` gives the same verdicts.
"""

from __future__ import annotations

import itertools
import json
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Final, TypeVar

import msgspec
import zenoh

from schemas import (
    BY_NAME,
    ENDPOINTS,
    JOINT_INDEX,
    CancelGoalRequest,
    EndpointInfo,
    Event,
    GatewayInfo,
    String,
)

from ..client import Robot
from ..transport import CODEC
from ..transport.errors import GatewayError
from ..transport.keys import gateway_key
from .registry import CheckFailed, Skip

T = TypeVar("T")

#: Seconds of robot time a topic is sampled for its rate and ranges, at least.
SAMPLE_S: Final = 2.0
#: Topics of images: only their stamps and the newest message are kept.
IMAGE_QOS: Final = "image"


@dataclass
class Options:
    """What the owner allowed and how long the suite may wait."""

    allow_motion: bool = False
    allow_base: bool = False
    #: seconds of robot time each topic is sampled
    duration: float = SAMPLE_S
    #: seconds (wall) to wait for a reply, a message or the end of a motion
    timeout: float = 10.0
    #: nominal rates (Hz) given on the command line, by plain name; they win
    rates: dict[str, float] = field(default_factory=dict)


@dataclass
class Sample:
    """What one topic published during the sampling window."""

    name: str
    times: list[float] = field(default_factory=list)  #: time.monotonic() of arrival
    stamps: list[int] = field(default_factory=list)  #: robot time, ns (-1: no stamp)
    messages: list[Any] = field(default_factory=list)  #: all (images: the newest)
    keep_all: bool = True

    def add(self, msg: Any) -> None:
        self.times.append(time.monotonic())
        self.stamps.append(stamp_ns(msg))
        if self.keep_all:
            self.messages.append(msg)
        else:
            self.messages[:] = [msg]

    @property
    def count(self) -> int:
        return len(self.times)

    def robot_span(self) -> float:
        """Seconds of robot time between the first and the last stamp (0: no stamps)."""
        st = [s for s in self.stamps if s >= 0]
        return (st[-1] - st[0]) * 1e-9 if len(st) >= 2 else 0.0

    def rate(self) -> float:
        """Messages received per second of robot time (stamps), else of wall time."""
        span = self.robot_span()
        if span <= 0 and len(self.times) >= 2:
            span = self.times[-1] - self.times[0]
        return (self.count - 1) / span if span > 0 and self.count >= 2 else 0.0

    def published_rate(self) -> float:
        """The rate the robot publishes at (Hz of robot time), from the stamps' spacing:
        one over the lower quartile of the intervals, so messages lost on the way (a
        loaded machine drops state samples rather than queue them) do not count against
        the robot; 0 without stamps."""
        st = [x for x in self.stamps if x >= 0]
        gaps = sorted(b - a for a, b in itertools.pairwise(st) if b > a)
        if not gaps:
            return 0.0
        return 1e9 / gaps[len(gaps) // 4]


def stamp_ns(msg: Any) -> int:
    """A message's robot time in ns: ``header.stamp``, RobotServerState's ``timestamp``,
    or -1 for a message without one."""
    h = getattr(msg, "header", None)
    if h is not None:
        return int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)
    ts = getattr(msg, "timestamp", None)
    if isinstance(ts, int):
        return ts
    return -1


@dataclass
class Answer:
    """A raw query's answer: the decoded ``ok`` reply or ``err`` payload (None if not)."""

    ok: Any = None
    err: Any = None

    def code(self) -> str:
        return str(self.err.get("code", "")) if isinstance(self.err, dict) else ""

    def field(self) -> str:
        return str(self.err.get("field", "")) if isinstance(self.err, dict) else ""


def decode_any(payload: bytes, encoding: str) -> Any:
    if encoding.startswith("application/json") or payload[:1] == b"{":
        return json.loads(payload)
    return msgspec.msgpack.decode(payload)


class Context:
    """The connection and the state the checks share (see the module)."""

    def __init__(self, robot: Robot, options: Options) -> None:
        self.robot = robot
        self.options = options
        self._samples: dict[str, Sample] | None = None
        self._limits: dict[str, tuple[float, float]] | None = None
        self.limits_source = ""
        self._events: list[Event] = []
        self._lock = threading.Lock()
        self._events_sub = robot.events(self._on_event)

    def close(self) -> None:
        self._events_sub.close()

    # --- the robot's own joint limits ---------------------------------------------------

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """Each joint's range (rad) from the URDF the gateway serves on
        ``_gateway/robot_description`` (the robot's own description, not this
        package's); empty when it serves none (``limits_source`` says why)."""
        if self._limits is None:
            self._limits, self.limits_source = self._read_limits()
        return self._limits

    def _read_limits(self) -> tuple[dict[str, tuple[float, float]], str]:
        key = gateway_key("robot_description", self.robot.node.namespace)
        try:
            urdf = self.robot.node.query(key, String, None, self.options.timeout).data
            root = ET.fromstring(urdf)
        except (GatewayError, ET.ParseError) as e:
            return {}, f"no robot description on _gateway/robot_description ({e})"
        out = {}
        for j in root.iter("joint"):
            lim = j.find("limit")
            name = j.get("name", "")
            if name in JOINT_INDEX and lim is not None and j.get("type") == "revolute":
                out[name] = (float(lim.get("lower", "nan")), float(lim.get("upper", "nan")))
        return out, f"the URDF of _gateway/robot_description ({len(out)} joints)"

    # --- what the gateway serves ------------------------------------------------------

    @property
    def info(self) -> GatewayInfo:
        return self.robot.info

    def served(self, name: str) -> str:
        return self.robot.resolve(name)[0]

    def listed(self, name: str) -> EndpointInfo | None:
        served = self.served(name)
        return next((e for e in self.info.endpoints if e.name == served), None)

    def available(self, name: str) -> bool:
        e = self.listed(name)
        return e is not None and e.available

    def unavailable_reason(self, name: str) -> str:
        e = self.listed(name)
        if e is None:
            return f"unavailable: {self.served(name)} is not in _gateway/info"
        return (
            f"unavailable: _gateway/info lists {e.name} as unavailable "
            f"(backend {self.info.backend})"
        )

    def need(self, *names: str) -> None:
        """Skip a read-only check whose endpoints the gateway lists as unavailable."""
        for n in names:
            if not self.available(n):
                raise Skip(self.unavailable_reason(n))

    def need_motion(self, *names: str) -> None:
        """A motion check the owner asked for cannot run: that is a failure (the robot
        cannot be shown to move as the document says), with the reason."""
        if self.info.read_only:
            raise CheckFailed(
                "read_only: the gateway runs --read-only and refuses every command; "
                "motion cannot be checked"
            )
        for n in names:
            if not self.available(n):
                raise CheckFailed(self.unavailable_reason(n))

    # --- the shared sample of every topic ---------------------------------------------

    def sample(self, name: str) -> Sample:
        """The sample of topic ``name`` (plain or twin), taken once for all checks: every
        available topic at once, for ``duration`` s of robot time (at least three messages
        each, within ``timeout``)."""
        if self._samples is None:
            self._samples = self._take_samples()
        e = BY_NAME[name]
        return self._samples.get(e.name) or Sample(e.name)

    def _take_samples(self) -> dict[str, Sample]:
        out: dict[str, Sample] = {}
        # images apart: decoding them costs this process (and rendering them the
        # robot's) what would drop state samples if both ran at once
        for images in (False, True):
            topics = [
                e
                for e in ENDPOINTS
                if e.kind == "pub" and (e.qos == IMAGE_QOS) == images and self.available(e.name)
            ]
            # (a renderer may take a while to start rendering once watched)
            out.update(
                self._sample_window(
                    [e.name for e in topics], keep_all=not images, patience=2.0 if images else 1.0
                )
            )
        return out

    def _sample_window(
        self, names: list[str], keep_all: bool, patience: float = 1.0
    ) -> dict[str, Sample]:
        """Sample ``names`` at once until ``duration`` s of robot time have passed (by
        the stamps of any of them) and each has three messages (a rate needs two
        intervals), or ``timeout``."""
        out = {n: Sample(n, keep_all=keep_all) for n in names}
        subs = [self.robot.subscribe(n, self._locked(s.add), keep=1) for n, s in out.items()]
        try:
            t0 = time.monotonic()
            deadline = t0 + patience * max(self.options.timeout, 2 * self.options.duration)

            def done() -> bool:
                with self._lock:
                    spans = [s.robot_span() for s in out.values()]
                    counts = [s.count for s in out.values()]
                covered = max(spans, default=0.0) >= self.options.duration
                if not any(spans):
                    covered = time.monotonic() - t0 >= self.options.duration
                return covered and all(c >= 3 for c in counts)

            poll(done, deadline)
        finally:
            for sub in subs:
                sub.close()
        return out

    def _locked(self, fn: Callable[[Any], None]) -> Callable[[Any], None]:
        def call(msg: Any) -> None:
            with self._lock:
                fn(msg)

        return call

    # --- robot time -------------------------------------------------------------------

    def robot_now(self, timeout: float | None = None) -> float:
        """The robot's time now (s): the stamp of the next joint feedback."""
        msg = self.robot.next("/feedback/joint", timeout=timeout or self.options.timeout)
        return stamp_ns(msg) * 1e-9

    # --- events -----------------------------------------------------------------------

    def _on_event(self, ev: Event) -> None:
        with self._lock:
            self._events.append(ev)

    def event_mark(self) -> int:
        with self._lock:
            return len(self._events)

    def next_event(self, source: str, mark: int, timeout: float | None = None) -> Event | None:
        """The first ``_gateway/events`` record from ``source`` (a served name) after
        ``mark``, or None within ``timeout``."""

        def find() -> Event | None:
            with self._lock:
                return next((e for e in self._events[mark:] if e.source == source), None)

        return poll(find, time.monotonic() + (timeout or self.options.timeout))

    # --- the raw wire -----------------------------------------------------------------

    @property
    def session(self) -> zenoh.Session:
        return self.robot.node.session

    def key(self, name: str) -> str:
        return self.robot.node.key(self.served(name))

    def ask(self, key: str, payload: bytes | None, encoding: str = "application/json") -> Answer:
        """One query on a raw key with a raw payload; CheckFailed when nothing answers."""
        replies = self.session.get(
            key,
            payload=payload,
            encoding=zenoh.Encoding(encoding) if payload is not None else None,
            timeout=self.options.timeout,
        )
        for r in replies:
            if r.ok is not None:
                return Answer(ok=decode_any(r.ok.payload.to_bytes(), str(r.ok.encoding)))
            assert r.err is not None
            raw = r.err.payload.to_bytes()
            try:
                return Answer(err=decode_any(raw, str(r.err.encoding)))
            except (ValueError, msgspec.DecodeError):
                text = raw.decode("utf-8", "replace")
                if text.strip().lower() == "timeout":
                    break
                return Answer(err={"code": "", "message": text})
        raise CheckFailed(f"{key}: no answer within {self.options.timeout:g} s")

    def call_raw(self, name: str, payload: bytes, encoding: str = "application/json") -> Answer:
        return self.ask(self.key(name), payload, encoding)

    def goal_raw(
        self, name: str, goal: bytes, goal_id: str = "", encoding: str = "application/json"
    ) -> Answer:
        """A raw ``send_goal``: ``goal`` is the goal's own payload (JSON text)."""
        body = b'{"goal": ' + goal + (f', "goal_id": "{goal_id}"'.encode() if goal_id else b"")
        a = self.ask(f"{self.key(name)}/_action/send_goal", body + b"}", encoding)
        # the field is named in the send_goal request ("goal.target") or in the goal
        # ("target"): both name the goal's field; the checks compare the goal's
        if isinstance(a.ok, dict) and str(a.ok.get("field", "")).startswith("goal."):
            a.ok["field"] = a.ok["field"][len("goal.") :]
        return a

    def cancel_raw(self, name: str, goal_id: str) -> Answer:
        payload = CODEC.encode(CancelGoalRequest(goal_id=goal_id), "json")
        return self.ask(f"{self.key(name)}/_action/cancel_goal", payload)

    def put_raw(self, name: str, payload: bytes, encoding: str = "application/json") -> Event:
        """Publish a raw command and return the event it causes; CheckFailed if none."""
        served = self.served(name)
        mark = self.event_mark()
        self.session.put(
            self.key(name),
            payload,
            encoding=zenoh.Encoding(encoding),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        ev = self.next_event(served, mark)
        if ev is None:
            raise CheckFailed(
                f"{served}: no _gateway/events record within {self.options.timeout:g} s "
                f"for {payload[:60]!r}"
            )
        return ev

    # --- nothing moves ----------------------------------------------------------------

    @contextmanager
    def still(self, what: str) -> Iterator[None]:
        """Fail if the joints move or a motion is queued while the block runs (for
        refusals of bad input: nothing may move)."""
        if not self.available("/feedback/robot_server_state"):
            yield
            return
        before = self.robot.next("/feedback/robot_server_state", timeout=self.options.timeout)
        yield
        after = self.robot.next("/feedback/robot_server_state", timeout=self.options.timeout)
        if after.latest_queued_id != before.latest_queued_id:
            raise CheckFailed(
                f"{what}: latest_queued_id went {before.latest_queued_id} -> "
                f"{after.latest_queued_id}: a refused input queued a motion"
            )
        moved = max(
            (abs(a - b) for a, b in zip(after.joint_position, before.joint_position, strict=False)),
            default=0.0,
        )
        if moved > 2e-3:
            raise CheckFailed(f"{what}: the joints moved by up to {moved:.4f} rad")


def poll(pred: Callable[[], T], deadline: float, interval: float = 0.01) -> T:
    """Poll ``pred`` until it returns a true value or the deadline (monotonic) passes;
    returns the last value."""
    while True:
        v = pred()
        if v or time.monotonic() >= deadline:
            return v
        time.sleep(interval)


__all__ = ["Answer", "Context", "Options", "Sample", "poll", "stamp_ns"]
