"""Play an MCAP recording back onto Zenoh (a file's summary: :mod:`.fileinfo`).

A replay goes by default into the namespace ``replay`` (keys ``replay/feedback/...``),
where it answers ``_gateway/info`` (backend ``replay``) and holds ``_gateway/alive``,
so ``rgw echo``, ``rgw view`` and the SDK connect to it as to a robot. It refuses a
namespace where a gateway is alive: a replay never publishes over a live robot's
state. Command topics are not replayed unless asked (``commands=True``); with a live
robot in the namespace, only they are, so a recorded session can drive a robot again.

Pacing follows each message's ``log_time`` (the gateway's clock: simulated time for a
simulator, see :mod:`gateway.record.recorder`) divided by ``rate``; ``step`` plays one
message (0) or that many recorded seconds per step. A recording of a simulator also
replays its clock: the recorded ``clock`` topic, or, if it was not recorded, a clock
made from the messages' times, at most 100 Hz.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

import msgspec
import zenoh
from mcap.records import Channel

from schemas import (
    BY_NAME,
    Clock,
    EndpointInfo,
    Event,
    GatewayInfo,
    GoalStatusArray,
    String,
    TFMessage,
    Time,
    message_type,
)

from ..transport import CODEC, QOS, Format, Node, PayloadError
from ..transport.keys import gateway_key, key_of
from ..transport.node import encoding_of
from .channels import feedback_struct
from .fileinfo import FileInfo, file_info, ordered_messages
from .mcapfile import Scan

#: s that the replay's new publishers wait in all for the subscribers to be known
MATCH_WAIT_S: Final = 1.0

__all__ = ["DEFAULT_NAMESPACE", "FileInfo", "PlayStats", "Player", "Refused", "file_info"]

DEFAULT_NAMESPACE: Final = "replay"
DESCRIPTION_TOPIC: Final = "/robot_description"


class Refused(RuntimeError):
    """The replay would publish over a live robot, or has nothing to publish."""


#: What the catalog lists as command topics (a robot subscribes to them): the only
#: topics ``commands=True`` sends to a live robot, whatever a file says its channels are.
COMMAND_TOPICS: Final = frozenset(n for n, e in BY_NAME.items() if e.kind == "sub")
#: Characters a replayed key never holds: Zenoh's wildcards and selector syntax.
_KEY_FORBIDDEN: Final = frozenset("*$?#")


class BadKey(ValueError):
    """A channel's topic is no key a replay may publish on; the message says why."""


def replay_key(topic: str) -> str:
    """The key (without namespace) a channel of ``topic`` is published on: its name
    without the leading slash, refused when it is no plain key expression (empty chunks,
    wildcards, selector characters)."""
    key = topic[1:] if topic.startswith("/") else topic
    bad = sorted(set(key) & _KEY_FORBIDDEN)
    if not key or key.endswith("/") or key.startswith("/") or "//" in key:
        raise BadKey(f"topic {topic!r} is no key: empty, or with an empty chunk")
    if bad:
        raise BadKey(f"topic {topic!r} holds {''.join(bad)!r}: wildcards are never replayed")
    if any(c.isspace() or ord(c) < 0x20 for c in key):
        raise BadKey(f"topic {topic!r} holds white space or control characters")
    try:
        zenoh.KeyExpr(key)
    except Exception as e:
        raise BadKey(f"topic {topic!r} is no valid key expression: {e}") from None
    return key


@dataclass
class Track:
    """One channel of the file, as the player publishes it. ``command``: the catalog
    lists its topic as a command topic (the file's ``kind`` is not trusted for that)."""

    topic: str
    key: str
    kind: str
    schema_name: str
    struct: type[msgspec.Struct] | None
    qos: str
    command: bool = False
    problem: str = ""  # why it is not played (a bad key)

    @property
    def is_command(self) -> bool:
        return self.command


def track_of(ch: Channel, schema_name: str) -> Track:
    meta = dict(ch.metadata)
    kind = meta.get("kind", "pub")
    plain = meta.get("plain_name", "")
    try:
        key, problem = replay_key(ch.topic), ""
    except BadKey as bad:
        key, problem = "", str(bad)
    command = ch.topic in COMMAND_TOPICS
    e = BY_NAME.get(ch.topic) or BY_NAME.get(plain)
    struct: type[msgspec.Struct] | None = None
    if kind in ("pub", "sub") and e is not None:
        struct = message_type(e)
    elif kind == "feedback" and e is not None and e.kind == "act":
        struct = feedback_struct(e.type)
    elif kind == "status":
        struct = GoalStatusArray
    elif kind == "clock":
        struct = Clock
    elif kind == "events":
        struct = Event
    elif kind == "tf":
        struct = TFMessage
    if command and e is not None:  # a command's type is the catalog's, not the file's
        struct = message_type(BY_NAME[ch.topic])
    qos = meta.get("qos") or ("command" if command else "state")
    if qos not in QOS:
        qos = "command" if command else "state"
    return Track(ch.topic, key, kind, schema_name, struct, qos, command, problem)


@dataclass
class PlayStats:
    messages: int = 0
    position: float = 0.0  # recorded seconds played
    skipped_commands: int = 0
    undecodable: int = 0  # messages whose body is not the JSON it should be: skipped
    bad_keys: int = 0  # messages on channels whose topic is no plain key: skipped
    too_large: int = 0  # messages over the reader's limit: skipped
    complete: bool = True
    problem: str = ""
    per_topic: dict[str, int] = field(default_factory=dict)

    def skipped_text(self) -> str:
        """What was skipped for being unfit to publish, in words ("" when nothing)."""
        parts = [
            f"{n:,} {what}"
            for n, what in (
                (self.undecodable, "messages whose body is not JSON"),
                (self.bad_keys, "messages on topics that are no plain key"),
                (self.too_large, "messages over the size limit"),
            )
            if n
        ]
        return f"; skipped {', '.join(parts)}" if parts else ""


class Player:
    """Publishes a recording on ``node`` (whose namespace is where it plays).

    ``rate`` scales time (2: twice as fast); ``step`` None plays in time, 0 one message
    per ``step_input()`` call, S > 0 that many recorded seconds per call (which returns
    False to stop). ``topics`` limits what is played (MCAP topic names).
    """

    def __init__(
        self,
        node: Node,
        info: FileInfo,
        *,
        rate: float = 1.0,
        step: float | None = None,
        commands: bool = False,
        topics: list[str] | None = None,
        step_input: Callable[[], bool] | None = None,
        on_progress: Callable[[PlayStats], None] | None = None,
    ) -> None:
        if not rate > 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        if step is not None and step < 0:
            raise ValueError(f"step must be >= 0 seconds, got {step}")
        self.node = node
        self.info = info
        self.rate = rate
        self.step = step
        self.commands = commands
        self.topics = set(topics) if topics else None
        self.step_input = step_input
        self.on_progress = on_progress
        self.fmt: Format = node.output_format
        self.live_robot = ""
        #: a live robot's own command topics (its ``_gateway/info``), when it is the target
        self.live_commands: frozenset[str] = frozenset()
        self._pubs: dict[int, Any] = {}
        self._match_deadline: float | None = None
        self._tracks: dict[int, Track] = {}
        self._clock_pub: Any = None
        self._description: String | None = None

    # --- where it plays ----------------------------------------------------------------

    def check_target(self) -> None:
        """Refuse a namespace where a gateway is alive, unless only commands are sent."""
        ns = self.node.namespace
        alive = False
        for reply in self.node.session.liveliness().get(gateway_key("alive", ns), timeout=1.0):
            if reply.ok is not None:
                alive = True
        if not alive:
            return
        what = "a gateway"
        served: frozenset[str] = frozenset()
        try:
            gi = self.node.query(gateway_key("info", ns), GatewayInfo, timeout=2.0)
            what = "another replay" if gi.backend == "replay" else f"a live robot ({gi.backend})"
            served = frozenset(e.name for e in gi.endpoints if e.kind == "sub")
        except Exception:
            pass
        where = f"namespace {ns!r}" if ns else "the root namespace"
        if self.commands and what.startswith("a live robot"):
            self.live_robot = what
            self.live_commands = served & COMMAND_TOPICS
            return
        raise Refused(
            f"{what} is serving {where}: a replay never publishes over a robot's state; "
            f"play into another namespace (--namespace, default {DEFAULT_NAMESPACE!r})"
            + ("" if self.commands else ", or add --commands to send only its commands")
        )

    def _serve_info(self, played: list[Track]) -> None:
        ns = self.node.namespace
        recorded: dict[str, Any] = {}
        with contextlib.suppress(ValueError):
            recorded = json.loads(self.info.metadata.get("gateway_info", "{}"))
        names = {t.topic for t in played}
        eps = []
        for e in recorded.get("endpoints", []):
            n = e.get("name", "")
            if n in names:
                eps.append(
                    EndpointInfo(
                        name=n,
                        key=key_of(n, ns),
                        kind=e.get("kind", "pub"),
                        type=e.get("type", ""),
                        plain_name=e.get("plain_name", n),
                    )
                )
        gi = GatewayInfo(
            version=str(recorded.get("version", "")),
            backend="replay",
            clock=self.info.clock,
            names=str(recorded.get("names", "sim")),
            namespace=ns,
            encoding=f"application/{self.fmt}",
            endpoints=eps,
        )
        node = self.node
        node.queryable(gateway_key("info", ns), lambda q, _p, fmt: node.reply(q, gi, fmt))
        node.declare_token(gateway_key("alive", ns))

    def _serve_description(self, data: bytes) -> None:
        if self._description is not None:
            return
        try:
            self._description = String(data=msgspec.json.decode(data)["data"])
        except (msgspec.DecodeError, KeyError, TypeError):
            return
        node, desc = self.node, self._description
        node.queryable(
            gateway_key("robot_description", node.namespace),
            lambda q, _p, f: node.reply(q, desc, f),
        )

    def _publisher(self, key: str, qos: str) -> Any:
        # The class's priority, but blocking rather than dropping when a link is busy
        # (images excepted): a replay is worth nothing if it loses messages, and unlike a
        # robot it can afford to wait.
        opts = dict(QOS.get(qos, QOS["state"]))
        if qos != "image":
            opts["congestion_control"] = zenoh.CongestionControl.BLOCK
        pub = self.node._keep(
            self.node.session.declare_publisher(
                key_of(key, self.node.namespace), encoding=encoding_of(self.fmt), **opts
            )
        )
        # A new publisher knows the subscribers only once the router has told it, and
        # what it puts before that goes nowhere: a replay at --rate 50 sent its 200
        # messages within 4 ms and a subscriber got a third of them on a loaded machine.
        # Each new publisher waits for a match, all of them together MATCH_WAIT_S at most
        # (a replay into a network with nobody listening pays it once).
        if self._match_deadline is None:
            self._match_deadline = time.monotonic() + MATCH_WAIT_S
        while not pub.matching_status.matching and time.monotonic() < self._match_deadline:
            time.sleep(0.005)
        return pub

    def _prepare(self, ch: Channel, state: Scan) -> Track:
        sch = state.schemas.get(ch.schema_id)
        t = track_of(ch, sch.name if sch else "")
        self._tracks[ch.id] = t
        return t

    def _encode(self, t: Track, data: bytes) -> bytes | None:
        """The body as the replay sends it; None when it is not JSON (skipped)."""
        try:
            obj = msgspec.json.decode(data)
        except msgspec.DecodeError:
            return None
        if self.fmt == "json":
            return data
        if t.struct is not None:
            try:
                return CODEC.encode(CODEC.decode(data, t.struct, "json"), "msgpack")
            except PayloadError:
                pass  # a refused command, say: send what was sent
        return msgspec.msgpack.encode(obj)

    # --- playing -----------------------------------------------------------------------

    def run(self, stop: threading.Event | None = None) -> PlayStats:
        stop = stop or threading.Event()
        stats = PlayStats()
        state = Scan()
        if not self.live_robot:
            self._serve_info(self._planned_tracks())
        synth_clock = (
            self.info.clock == "sim"
            and not self.live_robot
            and not any(t.kind == "clock" for t in self._planned_tracks())
        )
        t0_log: int | None = None
        w0 = time.perf_counter()
        last_clock = -(10**18)
        step_until: int | None = None
        last_report = 0.0
        for ch, m in ordered_messages(self.info, state):
            if stop.is_set():
                break
            t = self._tracks.get(ch.id) or self._prepare(ch, state)
            if self.topics is not None and t.topic not in self.topics:
                continue
            if t.problem:
                stats.bad_keys += 1
                continue
            if t.is_command and not self.commands:
                stats.skipped_commands += 1
                continue
            if t.kind == "description" and t.topic == DESCRIPTION_TOPIC:  # served, not published
                if not self.live_robot:
                    self._serve_description(m.data)
                continue
            if self.live_robot and t.topic not in self.live_commands:
                continue
            if t0_log is None:
                t0_log = m.log_time
            pos = m.log_time - t0_log
            if self.step is not None:
                if step_until is None or pos > step_until:
                    if self.step_input is None or not self.step_input():
                        break
                    step_until = pos + int(self.step * 1e9)
            else:
                due = w0 + pos / 1e9 / self.rate
                while not stop.is_set():
                    left = due - time.perf_counter()
                    if left <= 0:
                        break
                    stop.wait(min(left, 0.1))
                if stop.is_set():
                    break
            pub = self._pubs.get(ch.id)
            if pub is None:
                pub = self._pubs[ch.id] = self._publisher(t.key, t.qos)
            if synth_clock and m.log_time - last_clock >= 10_000_000:
                self._put_clock(m.log_time)
                last_clock = m.log_time
            body = self._encode(t, m.data)
            if body is None:
                stats.undecodable += 1
                continue
            pub.put(body)
            stats.messages += 1
            stats.per_topic[t.topic] = stats.per_topic.get(t.topic, 0) + 1
            stats.position = pos / 1e9
            if self.on_progress is not None:
                now = time.perf_counter()
                if now - last_report >= 0.1:
                    last_report = now
                    self.on_progress(stats)
        stats.complete, stats.problem = state.complete, state.problem
        stats.too_large = state.too_large
        if self.on_progress is not None:
            self.on_progress(stats)
        return stats

    def _planned_tracks(self) -> list[Track]:
        out = []
        for t, ti in self.info.topics.items():
            if self.topics is not None and t not in self.topics:
                continue
            if t in COMMAND_TOPICS and not self.commands:
                continue
            try:
                key = replay_key(t)
            except BadKey:
                continue
            out.append(Track(t, key, ti.kind, ti.schema_name, None, "state", t in COMMAND_TOPICS))
        return out

    def _put_clock(self, t_ns: int) -> None:
        if self._clock_pub is None:
            self._clock_pub = self._publisher("clock", "state")
        self._clock_pub.put(
            CODEC.encode(
                Clock(clock=Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)),
                self.fmt,
            )
        )
