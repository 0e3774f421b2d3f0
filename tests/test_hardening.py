"""Hardening: what a hostile or broken client sends is refused, briefly, and moves nothing.

Every test talks to a real gateway through a plain Zenoh session on loopback, the way an
attacker (or a client in another language) would, with raw bytes.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from backends import NullBackend
from gateway.server import Gateway

from .conftest import free_port, locator, wait_until


class Raw:
    """A plain Zenoh peer connected to the gateway, collecting ``_gateway/events``."""

    def __init__(self, port: int) -> None:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", json.dumps([locator(port)]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        self.session = zenoh.open(conf)
        self.events: list[dict[str, Any]] = []
        self.event_sizes: list[int] = []
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber("_gateway/events", self._on_event)

    def _on_event(self, s: zenoh.Sample) -> None:
        import msgspec

        raw = s.payload.to_bytes()
        with self._lock:
            self.event_sizes.append(len(raw))
            self.events.append(msgspec.msgpack.decode(raw))

    def put_json(self, key: str, obj: Any) -> None:
        self.put(key, json.dumps(obj).encode(), "application/json")

    def put(self, key: str, payload: bytes, encoding: str = "application/json") -> None:
        self.session.put(key, payload, encoding=zenoh.Encoding(encoding))

    def get(self, key: str, payload: bytes | None = None, timeout: float = 10.0) -> dict[str, Any]:
        """One reply as ``{"ok": ...}`` or ``{"err": ...}`` (JSON), with its size."""
        replies = self.session.get(
            key if payload is not None else key + "?encoding=json",
            payload=payload,
            encoding=zenoh.Encoding("application/json") if payload is not None else None,
            timeout=timeout,
        )
        for r in replies:
            if r.ok is not None:
                raw = r.ok.payload.to_bytes()
                return {"ok": json.loads(raw), "size": len(raw)}
            assert r.err is not None
            raw = r.err.payload.to_bytes()
            try:
                return {"err": json.loads(raw), "size": len(raw)}
            except ValueError:
                return {"err": raw.decode("utf-8", "replace"), "size": len(raw)}
        raise TimeoutError(key)

    def wait_events(self, n: int, timeout: float = 10.0) -> list[dict[str, Any]]:
        assert wait_until(lambda: len(self.events) >= n, timeout), self.events
        with self._lock:
            return list(self.events)

    def close(self) -> None:
        self.session.close()


@pytest.fixture
def null_gw(tmp_path: Path) -> Iterator[tuple[Gateway, Raw]]:
    port = free_port()
    gw = Gateway(NullBackend(), names="plain", listen=[locator(port)], state_dir=tmp_path)
    raw = Raw(port)
    try:
        assert wait_until(lambda: "ok" in raw.get("_gateway/info", timeout=2.0), 10)
        yield gw, raw
    finally:
        raw.close()
        gw.close()


# --- item 10: header stamps ------------------------------------------------------------


@pytest.mark.parametrize(
    ("stamp", "field", "words"),
    [
        ({"sec": 1, "nanosec": 10**9}, "header.stamp.nanosec", "999999999"),
        ({"sec": 1, "nanosec": 2**64}, "header.stamp.nanosec", "999999999"),
        ({"sec": 1, "nanosec": -1}, "header.stamp.nanosec", ">= 0"),
        ({"sec": int("9" * 4000)}, "header.stamp.sec", "2147483647"),
        ({"sec": -(2**31) - 1}, "header.stamp.sec", "-2147483648"),
    ],
    ids=["nanosec-1e9", "nanosec-2^64", "nanosec-negative", "sec-4000-digits", "sec-below-int32"],
)
def test_header_stamps_are_validated(
    null_gw: tuple[Gateway, Raw], stamp: dict[str, int], field: str, words: str
) -> None:
    _, raw = null_gw
    raw.put_json("control/joint_position", {"header": {"stamp": stamp}, "name": ["NECK1"]})
    ev = raw.wait_events(1)[0]
    assert ev["source"] == "/control/joint_position"
    assert ev["field"] == field and ev["code"] == "out_of_range", ev
    assert words in ev["message"]


def test_negative_stamps_are_accepted_as_in_ros(null_gw: tuple[Gateway, Raw]) -> None:
    _, raw = null_gw
    ok = {"header": {"stamp": {"sec": -5, "nanosec": 999_999_999}}, "name": ["NECK1"]}
    raw.put_json("control/joint_position", {**ok, "position": [0.0]})
    # The null backend has no joints: the only event is "unavailable", not a stamp error.
    ev = raw.wait_events(1)[0]
    assert ev["code"] == "unavailable", ev
