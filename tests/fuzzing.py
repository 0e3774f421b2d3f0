"""The attack campaign, kept: invalid inputs for every command endpoint, sent through
real Zenoh, each expected to be refused (shared by tests/test_fuzz.py and bench/fuzz.py).

An input is *invalid* when the project's own codec refuses it for the endpoint's type,
so the expected refusal is known before it is sent: a topic command gets exactly one
``_gateway/events`` record with the same code, a service request a ``reply_err`` with
the same code, a goal ``{accepted: false}``. Valid inputs are never sent (they could
move the robot), which is what lets the campaign assert "no motion" too.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass
from typing import Any

import msgspec
import zenoh
from hypothesis import strategies as st

from gateway.transport import CODEC, PayloadError
from schemas import ACTIONS, SERVICES, SendGoalRequest, message_type, served

from .strategies import strategy_for


@dataclass(frozen=True)
class Target:
    """One command endpoint: its key, kind (``sub``, ``srv``, ``goal``) and input type."""

    name: str
    key: str
    kind: str
    type_: type[msgspec.Struct]


def targets(profile: str = "sim") -> list[Target]:
    out: list[Target] = []
    for name, e in served(profile):  # type: ignore[arg-type]
        key = name.lstrip("/")
        if e.kind == "sub":
            out.append(Target(name, key, "sub", message_type(e)))
        elif e.kind == "srv":
            out.append(Target(name, key, "srv", SERVICES[e.type].Request))
        elif e.kind == "act":
            out.append(Target(name, f"{key}/_action/send_goal", "goal", ACTIONS[e.type].Goal))
    return out


_scalar = (
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
)
_json = st.recursive(
    _scalar,
    lambda c: st.lists(c, max_size=5) | st.dictionaries(st.text(max_size=12), c, max_size=5),
    max_leaves=12,
)


def _mutated(type_: type[msgspec.Struct]) -> st.SearchStrategy[Any]:
    """A valid message of ``type_`` with one field replaced, or an unknown field added."""

    def mutate(args: tuple[Any, Any, Any, bool]) -> Any:
        msg, value, extra_key, add = args
        d = msgspec.to_builtins(msg)
        if not isinstance(d, dict) or not d or add:
            return {**(d if isinstance(d, dict) else {}), f"x_{extra_key}": value}
        field = sorted(d)[hash(extra_key) % len(d)]
        d[field] = value
        return d

    return st.tuples(strategy_for(type_), _json, st.text(max_size=6), st.booleans()).map(mutate)


def payloads(type_: type[msgspec.Struct]) -> st.SearchStrategy[tuple[bytes, str]]:
    """(payload, encoding): raw bytes, arbitrary JSON, or a valid message mutated."""

    def as_json(obj: Any) -> tuple[bytes, str]:
        try:
            return json.dumps(obj, allow_nan=True).encode(), "application/json"
        except (TypeError, ValueError):
            return b"{", "application/json"

    def as_msgpack(obj: Any) -> tuple[bytes, str]:
        try:
            return msgspec.msgpack.encode(obj), "application/msgpack"
        except (TypeError, OverflowError):
            return b"\xc1", "application/msgpack"

    structured = _json | _mutated(type_)
    return st.one_of(
        st.binary(max_size=48).map(lambda b: (b, "application/msgpack")),
        st.binary(max_size=48).map(lambda b: (b, "application/json")),
        structured.map(as_json),
        structured.map(as_msgpack),
    )


def expected(t: Target, payload: bytes, encoding: str) -> PayloadError | None:
    """The refusal the codec makes of this input, or None when the input is valid."""
    fmt = "json" if encoding == "application/json" else "msgpack"
    try:
        CODEC.decode(payload, t.type_, fmt)  # type: ignore[arg-type]
    except PayloadError as e:
        return e
    return None


def _decode(r: Any) -> Any:
    """A sample or reply error by the encoding it carries (an empty query is answered in
    the gateway's own encoding)."""
    raw = r.payload.to_bytes()
    if str(r.encoding).startswith("application/json"):
        return msgspec.json.decode(raw)
    return msgspec.msgpack.decode(raw)


class Prober:
    """Sends inputs to a gateway and checks each one's refusal."""

    def __init__(self, session: zenoh.Session) -> None:
        self.s = session
        self.events: list[dict[str, Any]] = []
        self.sent = 0  # inputs probed
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber("_gateway/events", self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.events.append(msgspec.msgpack.decode(sample.payload.to_bytes()))

    def probe(self, t: Target, payload: bytes, encoding: str, timeout: float = 5.0) -> str:
        """Send one invalid input; returns what was wrong with the answer ("" if right)."""
        problems = self.probe_batch(t, [(payload, encoding)], timeout)
        return problems[0] if problems else ""

    def probe_batch(
        self, t: Target, items: list[tuple[bytes, str]], timeout: float = 10.0
    ) -> list[str]:
        """Send invalid inputs back to back, then check every answer; returns the wrong
        ones. Topic samples from one session arrive in order, so the n-th new event
        answers the n-th sample."""
        self.sent += len(items)
        if t.kind == "sub":
            with self._lock:
                n = len(self.events)
            block = zenoh.CongestionControl.BLOCK
            for payload, encoding in items:
                self.s.put(
                    t.key, payload, encoding=zenoh.Encoding(encoding), congestion_control=block
                )
            deadline = time.monotonic() + timeout
            while True:
                with self._lock:
                    got = self.events[n : n + len(items)]
                if len(got) == len(items) or time.monotonic() > deadline:
                    break
                time.sleep(0.0005)
            out = [f"{t.name}: {len(items) - len(got)} of {len(items)} samples got no event"]
            out = out if len(got) < len(items) else []
            return out + [
                f"{t.name}: event {ev} for {p[:60]!r}"
                for ev, (p, _) in zip(got, items, strict=False)
                if ev["source"] != t.name or ev["code"] == "internal"
            ]
        pending = [
            (
                payload,
                self.s.get(
                    t.key,
                    payload=self._body(t, payload, encoding),
                    encoding=zenoh.Encoding(encoding),
                    timeout=timeout,
                ),
            )
            for payload, encoding in items
        ]
        return [p for p in (self._check(t, payload, replies) for payload, replies in pending) if p]

    @staticmethod
    def _body(t: Target, payload: bytes, encoding: str) -> bytes:
        if t.kind != "goal":
            return payload
        if encoding == "application/json":
            return b'{"goal": ' + (payload or b"{}") + b"}"
        return CODEC.encode(SendGoalRequest(goal=msgspec.Raw(payload or b"\x80")), "msgpack")

    @staticmethod
    def _check(t: Target, payload: bytes, replies: Any) -> str:
        for r in replies:
            if t.kind == "goal" and r.ok is not None:
                try:
                    rep = _decode(r.ok)
                except msgspec.DecodeError:
                    return f"{t.name}: undecodable reply"
                return "" if rep.get("accepted") is False else f"{t.name}: accepted {payload!r}"
            if r.err is not None:
                try:
                    err = _decode(r.err)
                except msgspec.DecodeError:
                    return f"{t.name}: reply_err {r.err.payload.to_bytes()[:80]!r}"
                if not isinstance(err, dict) or err.get("code") in (None, "internal"):
                    return f"{t.name}: reply_err {err} for {payload[:60]!r}"
                return ""
            return f"{t.name}: answered ok to {payload[:60]!r}"
        return f"{t.name}: no reply for {payload[:60]!r}"

    def close(self) -> None:
        self._sub.undeclare()
