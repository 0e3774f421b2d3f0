"""Every type of the interface round-trips through MessagePack and JSON."""

from __future__ import annotations

import json

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import schemas as S
from cli.main import all_types
from gateway.transport import CODEC

from .strategies import strategy_for

TYPES = sorted(all_types().items())


@pytest.mark.slow
@pytest.mark.parametrize(("name", "type_"), TYPES, ids=[n for n, _ in TYPES])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_round_trip(name: str, type_: type, data: st.DataObject) -> None:
    msg = data.draw(strategy_for(type_))
    for fmt in ("msgpack", "json"):
        wire = CODEC.encode(msg, fmt)  # type: ignore[arg-type]
        assert CODEC.decode(wire, type_, fmt) == msg  # type: ignore[arg-type]


def test_every_type_has_a_strategy_and_a_schema() -> None:
    assert len(TYPES) > 60
    for _, t in TYPES:
        strategy_for(t)
        schema = msgspec.json.schema(t)
        assert json.dumps(schema)


def test_image_data_is_binary_in_msgpack_and_base64_in_json() -> None:
    img = S.Image(height=1, width=2, encoding="rgb8", step=6, data=bytes(range(6)))
    assert bytes(range(6)) in CODEC.encode(img, "msgpack")
    assert json.loads(CODEC.encode(img, "json"))["data"] == "AAECAwQF"


def test_standard_types_keep_their_ros_structure() -> None:
    odom = json.loads(CODEC.encode(S.Odometry(child_frame_id="base_footprint"), "json"))
    assert set(odom) == {"header", "child_frame_id", "pose", "twist"}
    assert set(odom["header"]["stamp"]) == {"sec", "nanosec"}
    assert set(odom["pose"]["pose"]["orientation"]) == {"x", "y", "z", "w"}
    assert odom["twist"]["twist"]["linear"] == {"x": 0.0, "y": 0.0, "z": 0.0}


def test_feedback_readers_ignore_unknown_fields() -> None:
    wire = json.dumps({"status": "Idle", "a_future_field": [1, 2]}).encode()
    assert CODEC.decode(wire, S.RobotServerState, "json").status == "Idle"


def test_time_conversions() -> None:
    t = S.Time.from_seconds(12.25)
    assert (t.sec, t.nanosec) == (12, 250_000_000)
    assert t.to_seconds() == 12.25


@pytest.mark.parametrize("t", [2.9999999999, 0.9999999996, 1e6 - 1e-10, -0.5, -1.9999999999])
def test_time_from_seconds_carries_a_rounded_second(t: float) -> None:
    stamp = S.Time.from_seconds(t)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert abs(stamp.to_seconds() - t) < 1e-6
