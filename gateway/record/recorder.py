"""Record a gateway's topics into MCAP, off the gateway's process.

Each subscription has a FIFO channel on Zenoh's side, so Zenoh's network thread never
waits for Python's GIL (it would stop reading the socket, and the gateway, which drops
rather than blocks, would drop samples); one thread per subscription stamps the samples
and queues the raw bytes, and one writer thread turns MessagePack into JSON and writes.
The gateway sees one more subscriber per key and nothing else.

Times: a message's ``log_time`` is the gateway's clock when it was published, in
nanoseconds: its own stamp (``header.stamp``, ``timestamp``, ``stamp``) when it has one
that agrees with the clock within a second, else the clock when it arrived. For a
simulator that clock is simulation time, estimated between ``clock`` samples (100 Hz)
from the rate they advance at, like ``ros2 bag record --use-sim-time``; for a robot it
is wall time. So a replay at rate 1 follows simulated time, whatever speed the
simulator ran at.

Ending: ``duration`` counts the gateway's clock and is checked whether or not messages
come (a quiet topic does not make it run on); the gateway's liveliness token is watched,
so a gateway that stops, crashes or loses its link ends the recording at once, with
``lost`` set and ``error`` saying so. Either way :meth:`Recorder.stop` closes the file
with its summary, readable.
"""

from __future__ import annotations

import contextlib
import json
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

import msgspec
import zenoh

import gateway
from schemas import GatewayInfo

from ..transport.codec import format_of
from ..transport.keys import gateway_key, key_of
from .channels import DESCRIPTION, ChannelSpec
from .mcapfile import MAX_MESSAGE_BYTES, DiskFull, RecordingFile

log = logging.getLogger("robot_gateway.record")

_STOP: Final = object()
#: the farthest ahead of the last ``clock`` sample that an estimate may go (sim ns)
_CLOCK_CAP_NS: Final = 20_000_000
#: ``duration`` also ends a recording whose messages stopped (or never came) once the
#: gateway's clock is this far past it (ns): messages flowing end it first, on their stamps
_DURATION_GRACE_NS: Final = 250_000_000


class SimClock:
    """Simulation time now, from the ``clock`` samples seen and the rate they advance."""

    def __init__(self) -> None:
        self._last: tuple[int, int] | None = None  # (sim ns, monotonic ns)
        self._rate = 1.0
        self.ready = threading.Event()

    def on_clock(self, sim_ns: int, mono_ns: int) -> None:
        last = self._last
        if last is not None and mono_ns > last[1] and sim_ns >= last[0]:
            inst = (sim_ns - last[0]) / (mono_ns - last[1])
            self._rate += 0.2 * (inst - self._rate)
        self._last = (sim_ns, mono_ns)
        self.ready.set()

    def at(self, mono_ns: int) -> int:
        last = self._last
        if last is None:
            return 0
        ahead = int((mono_ns - last[1]) * self._rate)
        return last[0] + max(0, min(ahead, _CLOCK_CAP_NS))


def stamp_ns(obj: Any) -> int:
    """The message's own time, 0 when it has none."""
    if not isinstance(obj, dict):
        return 0
    for part in ("header", "stamp", "clock"):
        v = obj.get(part)
        if isinstance(v, dict):
            if part == "header":
                v = v.get("stamp")
            if isinstance(v, dict):
                s, ns = v.get("sec", 0), v.get("nanosec", 0)
                if isinstance(s, int) and isinstance(ns, int):
                    return s * 1_000_000_000 + ns
    ts = obj.get("timestamp")
    if isinstance(ts, int):
        return ts
    tf = obj.get("transforms")
    if isinstance(tf, list) and tf:
        return stamp_ns(tf[0])
    return 0


@dataclass
class Stats:
    messages: int = 0
    data_bytes: int = 0
    file_bytes: int = 0
    dropped: int = 0
    undecodable: int = 0
    committed: int = 0  # messages in complete chunks on disk
    first_ns: int = 0
    last_ns: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    #: each topic's first and last log time (ns of the gateway's clock)
    span_ns: dict[str, tuple[int, int]] = field(default_factory=dict)
    #: samples dropped here, by topic (the queue to the writer was full)
    dropped_per_topic: dict[str, int] = field(default_factory=dict)

    @property
    def seconds(self) -> float:
        return (self.last_ns - self.first_ns) / 1e9 if self.messages else 0.0

    def missing(self, rates: dict[str, float]) -> dict[str, tuple[int, int]]:
        """Topic -> (recorded, expected) where fewer came than the topic's nominal rate
        (``rates``, Hz of the gateway's clock; ``_gateway/info`` declares them) over the
        span it was recorded for, by more than 1 % and one message: what the link, the
        gateway or this recorder lost (``dropped_per_topic`` is this recorder's part)."""
        out: dict[str, tuple[int, int]] = {}
        for topic, n in self.per_topic.items():
            rate = rates.get(topic, 0.0)
            span = self.span_ns.get(topic)
            if rate <= 0 or span is None:
                continue
            expected = round((span[1] - span[0]) / 1e9 * rate) + 1
            if expected - n > max(1, 0.01 * expected):
                out[topic] = (n, expected)
        return out


class Recorder:
    """Records ``channels`` of the gateway of ``info`` (on ``session``) into ``out``.

    ``start()`` subscribes (for a simulator, once the first ``clock`` sample came);
    ``stop()`` drains and finishes the file. ``duration`` (seconds of the gateway's
    clock) stops by itself; so do a full disk and a gateway that goes away (``error``
    says so; ``lost`` tells the second).
    """

    def __init__(
        self,
        session: zenoh.Session,
        info: GatewayInfo,
        channels: list[ChannelSpec],
        out: RecordingFile,
        *,
        duration: float | None = None,
        flush_every: float = 1.0,
        flush_bytes: int = 4 << 20,
        max_queued_bytes: int = 256 << 20,
        fifo: int = 10_000,
        extra_metadata: dict[str, str] | None = None,
    ) -> None:
        self.session = session
        self.info = info
        self.namespace = info.namespace
        self.channels = channels
        self.out = out
        self.duration = duration
        self.flush_every = flush_every
        self.flush_bytes = flush_bytes
        self.max_queued_bytes = max_queued_bytes
        self.sim = info.clock == "sim"
        self.clock = SimClock()
        self.stats = Stats()
        self.error = ""
        self.lost = False
        self.done = threading.Event()
        self._t0_ns = 0
        self._q: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._queued = 0
        self._qlock = threading.Lock()
        self._subs: list[Any] = []
        self._pullers: list[threading.Thread] = []
        self.fifo = fifo
        self._ids: dict[int, int] = {}
        self._thread = threading.Thread(target=self._write_loop, name="rgw-record", daemon=True)
        self._extra = extra_metadata or {}
        self._stopped = False

    # --- life -------------------------------------------------------------------------

    def start(self, clock_timeout: float = 5.0) -> None:
        self.out.metadata("robot_gateway", self._metadata())
        self.out.flush()
        self._watch_gateway()
        if self.sim:
            self._pull(key_of("clock", self.namespace), self._on_clock)
            if not self.clock.ready.wait(clock_timeout):
                raise TimeoutError(
                    f"the gateway runs on simulated time but published no clock within "
                    f"{clock_timeout:g} s"
                )
        self._t0_ns = self._now_ns()
        self._record_description()
        self._thread.start()
        for i, spec in enumerate(self.channels):
            self._pull(key_of(spec.key, self.namespace), self._handler(i))

    def _record_description(self) -> None:
        """The gateway's URDF as the first message of ``/robot_description``, so that
        Foxglove draws the robot from the file and a replay serves it again."""
        try:
            replies = self.session.get(
                key_of("_gateway/robot_description", self.namespace) + "?encoding=json",
                timeout=2.0,
            )
            body = next((r.ok.payload.to_bytes() for r in replies if r.ok is not None), b"")
        except Exception:
            body = b""
        if not body:
            return  # no robot model on this backend
        spec = DESCRIPTION
        t = self.clock.at(time.monotonic_ns()) if self.sim else time.time_ns()
        cid = self.out.channel(spec.topic, spec.schema_name, spec.schema(), spec.metadata())
        self.out.add(cid, t, t, body, 0)
        st = self.stats
        st.messages += 1
        st.data_bytes += len(body)
        st.per_topic[spec.topic] = 1
        st.first_ns = st.last_ns = t
        self.out.flush()
        st.committed += 1

    def _watch_gateway(self) -> None:
        """End the recording when the gateway's liveliness token goes (it stopped,
        crashed, or the link broke and Zenoh's lease ran out)."""

        def on_alive(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.DELETE or self.done.is_set():
                return
            self.lost = True
            self.error = (
                f"the gateway went away after {self.stats.seconds:.1f} s of recording: "
                "recording stopped; the file is closed and readable"
            )
            log.warning("%s", self.error)
            self.done.set()

        key = gateway_key("alive", self.namespace)
        self._subs.append(self.session.liveliness().declare_subscriber(key, on_alive))

    def _now_ns(self) -> int:
        """The gateway's clock now, as the recorder knows it."""
        return self.clock.at(time.monotonic_ns()) if self.sim else time.time_ns()

    def _pull(self, key: str, fn: Callable[[zenoh.Sample], None]) -> None:
        sub = self.session.declare_subscriber(key, zenoh.handlers.FifoChannel(self.fifo))
        handler = sub.handler

        def run() -> None:
            for sample in handler:  # ends when the subscriber is undeclared
                fn(sample)

        t = threading.Thread(target=run, name=f"rgw-record-{key}", daemon=True)
        t.start()
        self._subs.append(sub)
        self._pullers.append(t)

    def stop(self) -> Stats:
        """Stop recording and finish the file; idempotent."""
        if not self._stopped:
            self._stopped = True
            for s in self._subs:
                with contextlib.suppress(Exception):
                    s.undeclare()
            for t in self._pullers:
                t.join(timeout=2)
            if self._thread.is_alive():
                self._q.put(_STOP)
                self._thread.join()
            self.out.close()
            self.stats.file_bytes = self.out.bytes_written
            if self.out.full:
                self.stats.messages = self.stats.committed
            self.done.set()
        return self.stats

    def wait(self, timeout: float | None = None) -> bool:
        """True once recording stopped by itself (duration reached, disk full, error)."""
        return self.done.wait(timeout)

    def _metadata(self) -> dict[str, str]:
        return {
            "recorder": f"robot-gateway {gateway.__version__}",
            "contract_version": self.info.contract_version,
            "clock": self.info.clock,
            "names": self.info.names,
            "namespace": self.info.namespace,
            "backend": self.info.backend,
            "encoding": self.info.encoding,
            "started_wall": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "gateway_info": json.dumps(msgspec.to_builtins(self.info)),
            **self._extra,
        }

    # --- the pulling threads: stamp and queue, nothing more -----------------------------

    def _on_clock(self, sample: zenoh.Sample) -> None:
        mono = time.monotonic_ns()
        try:
            c = msgspec.msgpack.decode(sample.payload.to_bytes())
            t = c["clock"]
            self.clock.on_clock(int(t["sec"]) * 1_000_000_000 + int(t["nanosec"]), mono)
        except Exception:  # JSON, or not a clock: try JSON once, else ignore
            try:
                t = json.loads(sample.payload.to_bytes())["clock"]
                self.clock.on_clock(int(t["sec"]) * 1_000_000_000 + int(t["nanosec"]), mono)
            except Exception:
                pass

    def _handler(self, index: int) -> Callable[[zenoh.Sample], None]:
        sim, clock = self.sim, self.clock

        def on(sample: zenoh.Sample) -> None:
            now = clock.at(time.monotonic_ns()) if sim else time.time_ns()
            payload = sample.payload.to_bytes()
            n = len(payload)
            with self._qlock:
                # a message over what a reader accepts (mcapfile) is never written
                if self._queued + n > self.max_queued_bytes or n > MAX_MESSAGE_BYTES:
                    self.stats.dropped += 1
                    topic = self.channels[index].topic
                    per = self.stats.dropped_per_topic
                    per[topic] = per.get(topic, 0) + 1
                    return
                self._queued += n
            self._q.put((index, now, payload, str(sample.encoding)))

        return on

    # --- the writer thread ------------------------------------------------------------

    def _write_loop(self) -> None:
        dec_mp = msgspec.msgpack.Decoder()
        dec_js = msgspec.json.Decoder()
        enc_js = msgspec.json.Encoder()
        st, out = self.stats, self.out
        last_flush = time.monotonic()
        pending = 0
        pending_msgs = 0
        try:
            while True:
                try:
                    item = self._q.get(timeout=0.05)
                except queue.Empty:
                    item = None
                if item is _STOP:
                    break
                if item is not None:
                    index, now, payload, enc = item
                    with self._qlock:
                        self._queued -= len(payload)
                    spec = self.channels[index]
                    fmt = format_of(enc, payload)
                    try:
                        obj = dec_js.decode(payload) if fmt == "json" else dec_mp.decode(payload)
                    except msgspec.DecodeError:
                        st.undecodable += 1
                        continue
                    data = payload if fmt == "json" else enc_js.encode(obj)
                    own = stamp_ns(obj) if not spec.is_command else 0
                    t = own if own and abs(own - now) < 1_000_000_000 else now
                    cid = self._ids.get(index)
                    if cid is None:
                        cid = self._ids[index] = out.channel(
                            spec.topic, spec.schema_name, spec.schema(), spec.metadata()
                        )
                    out.add(cid, t, own or t, data, st.per_topic.get(spec.topic, 0))
                    st.messages += 1
                    st.data_bytes += len(data)
                    st.per_topic[spec.topic] = st.per_topic.get(spec.topic, 0) + 1
                    a, b = st.span_ns.get(spec.topic, (t, t))
                    st.span_ns[spec.topic] = (min(a, t), max(b, t))
                    if st.messages == 1:
                        st.first_ns = t
                    st.first_ns = min(st.first_ns, t)
                    st.last_ns = max(st.last_ns, t)
                    pending += len(data)
                    pending_msgs += 1
                if self.duration is not None and not self.done.is_set():
                    over = self._now_ns() - self._t0_ns - _DURATION_GRACE_NS
                    if st.seconds >= self.duration or over >= self.duration * 1e9:
                        self.done.set()
                mono = time.monotonic()
                if pending and (
                    pending >= self.flush_bytes or mono - last_flush >= self.flush_every
                ):
                    out.flush()
                    st.committed += pending_msgs
                    pending = pending_msgs = 0
                    last_flush = mono
                    st.file_bytes = out.bytes_written
            if pending:
                out.flush()
                st.committed += pending_msgs
        except DiskFull as e:
            self.error = (
                f"the disk is full ({e.strerror}): recording stopped; the file ends with its "
                f"last complete chunk ({st.committed} messages) and stays readable"
            )
            log.error("%s", self.error)
            self.done.set()
        except Exception as e:
            self.error = f"recording stopped: {type(e).__name__}: {e}"
            log.exception("the recorder's writer failed")
            self.done.set()
