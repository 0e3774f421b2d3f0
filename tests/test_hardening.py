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
        # Blocking, so that Zenoh does not drop a large sample's fragments on our side.
        self.session.put(
            key,
            payload,
            encoding=zenoh.Encoding(encoding),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )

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
                text = raw.decode("utf-8", "replace")
                if text.strip().lower() == "timeout":  # Zenoh's own: nobody answered
                    break
                return {"err": text, "size": len(raw)}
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


# --- item 2: oversize input is refused by its length -----------------------------------

MB = 1024 * 1024
#: Over every class limit (64 KiB) and under Zenoh's own (1 MiB), which holds only over the
#: network (a local sender's shared memory carries up to 16 MiB past it): this size always
#: reaches the gateway's length check.
BIG = 512 * 1024


def test_oversize_service_request_is_refused_by_length(null_gw: tuple[Gateway, Raw]) -> None:
    _, raw = null_gw
    value = "1," * (BIG // 2)  # a plausible list, 512 KiB of it
    body = json.dumps({"property_type": "SpeedRatio", "value": value}).encode()
    r = raw.get("control/set_property", body)
    assert r["err"]["code"] == "too_large", r["err"]
    assert f"payload is {len(body)} bytes" in r["err"]["message"]
    assert "65536" in r["err"]["message"]
    assert r["size"] < 300  # the refusal does not carry the request back


def test_oversize_goal_is_not_accepted(null_gw: tuple[Gateway, Raw]) -> None:
    _, raw = null_gw
    goal = {"target_mode": {"mode": 1, "mode_name": "x" * BIG}}
    body = json.dumps({"goal_id": "", "goal": json.dumps(goal)}).encode()
    r = raw.get("supervisor/change_system_mode/_action/send_goal", body)
    assert r["ok"]["accepted"] is False
    assert "a goal may be at most 65536 bytes" in r["ok"]["message"]
    assert r["size"] < 300


def test_oversize_command_gets_one_short_event(null_gw: tuple[Gateway, Raw]) -> None:
    _, raw = null_gw
    raw.put("control/joint_position", json.dumps({"name": ["A" * BIG]}).encode())
    ev = raw.wait_events(1)[0]
    assert ev["source"] == "/control/joint_position" and ev["code"] == "too_large", ev
    assert raw.event_sizes[0] < 300


@pytest.mark.slow
def test_a_request_zenoh_will_not_reassemble_leaves_the_gateway_serving(
    null_gw: tuple[Gateway, Raw],
) -> None:
    _, raw = null_gw
    big = b'{"property_type": "SpeedRatio", "value": "' + b"9" * (24 * MB) + b'"}'
    try:
        r = raw.get("control/set_property", big, timeout=3.0)
        assert r["err"]["code"] == "too_large"  # reassembled after all: refused by length
    except TimeoutError:
        pass  # dropped by Zenoh's own limit (transport/link/rx/max_message_size)
    assert "ok" in raw.get("_gateway/info")


# --- item 3: refusals quote a short, escaped prefix; logs are rate limited --------------

LONG = 60_000  # under the 64 KiB limit, so it reaches the checks that quote it


def test_a_refused_name_is_quoted_short_and_escaped(null_gw: tuple[Gateway, Raw]) -> None:
    _, raw = null_gw
    name = "\x1b[31m" + "N" * LONG
    raw.put_json("control/joint_position", {"name": [name], "position": [0.0]})
    ev = raw.wait_events(1)[0]
    assert ev["field"] == "name[0]" and ev["code"] == "unknown_name", ev
    assert "\x1b" not in ev["message"] and "\\x1b[31m" in ev["message"]
    assert f"({LONG + 5} characters)" in ev["message"]
    assert raw.event_sizes[0] < 600


@pytest.mark.parametrize(
    ("request_", "field"),
    [
        ({"property_type": "P" * LONG}, "property_type"),  # msgspec's enum message
        ({"property_type": "SpeedRatio", "value": "v" * LONG}, "value"),
        ({"property_type": "SpeedRatio", "k" * LONG: 1}, "k" * 32),  # an unknown field
    ],
    ids=["enum", "value", "unknown-field"],
)
def test_a_refused_request_is_answered_briefly(
    null_gw: tuple[Gateway, Raw], request_: dict[str, Any], field: str
) -> None:
    _, raw = null_gw
    r = raw.get("control/set_property", json.dumps(request_).encode())
    assert r["err"]["field"].startswith(field[:20]), r["err"]
    assert r["size"] < 700, r["err"]


@pytest.mark.slow
def test_refusal_logs_are_rate_limited_and_count_what_they_drop(
    null_gw: tuple[Gateway, Raw], caplog: pytest.LogCaptureFixture
) -> None:
    import logging

    from gateway.transport.limits import RefusalLog

    gw, raw = null_gw
    gw.node.refusals = RefusalLog(logging.getLogger("robot_gateway.transport"), 5, 1.0)
    n = 300
    with caplog.at_level(logging.INFO, logger="robot_gateway"):
        for _ in range(n):
            raw.put_json("control/joint_position", {"name": ["NOPE"], "position": [0.0]})
        events = raw.wait_events(n)
        assert len(events) == n  # one event per refused command, as the contract says
        assert wait_until(lambda: "suppressed" in caplog.text, 5.0)
    lines = [r.getMessage() for r in caplog.records if "/control/joint_position" in r.getMessage()]
    assert len(lines) == 6, lines  # five refusals, then the count of the others
    assert lines[-1] == f"/control/joint_position: {n - 5} more refusals suppressed in the last 1 s"


def test_quote_and_clip() -> None:
    from gateway.transport.limits import clip
    from schemas._base import quote

    assert quote("ok") == "'ok'"
    assert quote("\n" + "x" * 100, 4) == "'\\nxxx'... (101 characters)"
    assert quote(b"\x00" * 50, 2) == "b'\\x00\\x00'... (50 bytes)"
    assert clip("a\x00b") == "a\\x00b"
    assert clip("y" * 1000, 10) == "y" * 9 + "…"


# --- rgw sim|serve --read-only ----------------------------------------------------------


@pytest.mark.slow
def test_a_read_only_gateway_refuses_every_command_and_says_why(tmp_path: Path) -> None:
    from .conftest import GatewayProcess

    gp = GatewayProcess(free_port(), tmp_path, "--read-only")
    raw = Raw(gp.port)
    try:
        assert wait_until(lambda: _ok(raw, "_gateway/info"), 30, 0.1)
        assert raw.get("_gateway/info")["ok"]["read_only"] is True
        raw.put_json("control/cmd_vel", {"linear": {"x": 0.1}})
        ev = raw.wait_events(1)[0]
        assert ev["code"] == "read_only" and "read-only" in ev["message"], ev
        r = raw.get("control/set_property", json.dumps({"property_type": "ClearError"}).encode())
        assert r["err"]["code"] == "read_only", r
        goal = {"goal": {"target_mode": {"mode": 1}}}
        r = raw.get("supervisor/change_system_mode/_action/send_goal", json.dumps(goal).encode())
        assert r["ok"]["accepted"] is False and "read-only" in r["ok"]["message"], r
        # A read-only service still answers (here: unavailable on the null backend).
        r = raw.get("map_manager/get_map_list", b"{}")
        assert r["err"]["code"] == "unavailable", r
    finally:
        raw.close()
        gp.stop()


def _ok(raw: Raw, key: str) -> bool:
    try:
        return "ok" in raw.get(key, timeout=1.0)
    except TimeoutError:
        return False


# --- item 12: a clean shutdown is quiet -----------------------------------------------


@pytest.mark.slow
def test_a_clean_shutdown_of_rgw_sim_leaks_nothing(tmp_path: Path) -> None:
    """``rgw sim`` stopped by SIGTERM after a motion prints no "nanobind: leaked" lines
    (a gateway of before the core's loop printed about twenty: Ruckig objects alive at
    interpreter exit)."""
    from .conftest import GatewayProcess

    gp = GatewayProcess(free_port(), tmp_path, "--speed", "0", command="sim")
    raw = Raw(gp.port)
    try:
        assert wait_until(lambda: _ok(raw, "_gateway/info"), 60, 0.2)
        goal = {"goal": {"type": "MoveJoint", "motion_group": "Torso", "target": [0.02, 0.02, 0]}}
        r = raw.get("control/move_robot_sim/_action/send_goal", json.dumps(goal).encode())
        assert r["ok"]["accepted"] is True, r
        gid = r["ok"]["goal_id"]
        res = raw.get(
            "control/move_robot_sim/_action/get_result",
            json.dumps({"goal_id": gid}).encode(),
            timeout=60,
        )
        assert res["ok"]["status"] in (4, 6), res
    finally:
        raw.close()
        out = gp.stop()
    assert gp.proc.returncode == 0, out[-2000:]
    assert "leaked" not in out, out[-2000:]


def test_a_client_still_receives_large_samples(tmp_path: Path) -> None:
    """The input limits are the gateway's: a client's subscription to camera images
    (about 1 MB each) is not limited."""
    from gateway.transport import Node
    from schemas import Header, Image

    port = free_port()
    with (
        Node.open(listen=[locator(port)]) as server,
        Node.open(mode="client", connect=[locator(port)]) as client,
    ):
        got: list[int] = []
        client.subscribe("/camera/left_eye", Image, lambda m: got.append(len(m.data)))
        pub = server.publisher("/camera/left_eye", "state")
        img = Image(
            header=Header(frame_id="left_eye"),
            height=480,
            width=640,
            encoding="rgb8",
            step=1920,
            data=bytes(640 * 480 * 3),
        )
        assert wait_until(lambda: (pub.put(img), bool(got))[1], 10, 0.1)
    assert got[0] == 640 * 480 * 3
