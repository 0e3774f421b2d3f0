"""A bounded fuzz of every command endpoint through real Zenoh (the long one is
``bench/fuzz.py``): each invalid input is refused, nothing crashes, nothing moves."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import zenoh
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from backends.sim import SimBackend
from gateway.server import Gateway

from .conftest import free_port, locator, wait_until
from .fuzzing import Prober, Target, expected, payloads, targets

TARGETS = targets("sim")


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Prober, Any]]:
    port = free_port()
    b = SimBackend(speed=1.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path_factory.mktemp("fuzz"))
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([locator(port)]))
    s = zenoh.open(c)
    prober = Prober(s)
    try:
        assert wait_until(
            lambda: any(r.ok is not None for r in s.get("_gateway/info", timeout=1.0)), 30
        )
        assert wait_until(lambda: b.plant.time > 0.5, 10)  # settled at home
        yield b, prober, _q(b)
    finally:
        prober.close()
        s.close()
        gw.close()


def _q(b: SimBackend) -> Any:
    return np.array(b.plant.read()[1], dtype=float)


def test_every_command_endpoint_is_fuzzed() -> None:
    kinds = {t.kind for t in TARGETS}
    assert kinds == {"sub", "srv", "goal"}
    assert len([t for t in TARGETS if t.kind == "sub"]) >= 10


@pytest.mark.parametrize("target", TARGETS, ids=[t.key for t in TARGETS])
@settings(
    max_examples=70,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    database=None,
)
@given(data=st.data())
def test_invalid_input_is_refused(
    rig: tuple[SimBackend, Prober, Any], target: Target, data: st.DataObject
) -> None:
    _, prober, _ = rig
    payload, encoding = data.draw(payloads(target.type_))
    assume(expected(target, payload, encoding) is not None)  # only what must be refused
    problem = prober.probe(target, payload, encoding)
    assert problem == "", problem


def test_after_the_fuzz_nothing_moved_and_the_gateway_answers(
    rig: tuple[SimBackend, Prober, Any],
) -> None:
    b, prober, q_start = rig
    assert prober.sent >= 1500, prober.sent  # a few thousand, in well under a minute
    assert np.abs(_q(b) - q_start).max() < 0.01, "the robot held where it started"
    replies = list(prober.s.get("_gateway/info", timeout=5.0))
    assert replies and replies[0].ok is not None
