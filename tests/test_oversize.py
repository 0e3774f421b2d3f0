"""Oversize input from the client SDK: refused before it is sent, and nothing moves.

Past Zenoh's message limit on the gateway's session (1 MiB, or the 16 MiB of a local
sender's shared-memory pool) the gateway never sees a message: a 30 MB request used to
cross in full and then time out, a 30 MB command vanished without an event. The SDK
knows the gateway's input limits and refuses both at once, naming the limit. Real Zenoh
sessions, a real gateway on the simulated robot.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backends.sim import SimBackend
from gateway.client import PayloadError, Robot
from schemas import JOINT_NAMES

from .sim_helpers import prop, recording, sim_gateway, sim_wait

pytestmark = pytest.mark.slow  # a simulator per test (2-3 s each)

MB30 = 30_000_000
REST = 0.02  # rad/s: the fastest joint of a robot standing still


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[tuple[SimBackend, Robot]]:
    yield from sim_gateway(tmp_path, speed=1.0)


def fastest_joint(plant: Any) -> float:
    return float(np.abs(plant.read()[2]).max())


def test_a_30_mb_request_is_refused_unsent_naming_the_limit(
    rig: tuple[SimBackend, Robot],
) -> None:
    b, robot = rig
    with recording(b, fastest_joint) as rec:
        with pytest.raises(PayloadError) as e:
            # timeout=30: before the SDK checked sizes, this timed out (Timeout)
            robot.call(
                "/control/set_property",
                # valid but for its size (the number's padding), so it reaches the sending
                {"property_type": "SpeedRatio", "value": "0.5" + " " * MB30},
                timeout=30,
            )
        sim_wait(b, 0.2)
    assert e.value.code == "too_large", e.value
    assert "a request may be at most 65536 bytes" in e.value.message
    assert "not sent" in e.value.message
    assert max(rec.samples) < REST  # nothing moved
    assert prop(robot, "SpeedRatio", "0.5").success  # and the gateway serves on


def test_a_30_mb_command_is_refused_unsent_naming_the_limit(
    rig: tuple[SimBackend, Robot],
) -> None:
    b, robot = rig
    cmd = {
        # a valid command but for its size: the frame id has no rule of its own
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "f" * MB30},
        "name": [JOINT_NAMES[7]],
        "position": [0.5],
    }
    with recording(b, fastest_joint) as rec:
        with pytest.raises(PayloadError) as e:
            robot.publish("/control/joint_position", cmd)
        sim_wait(b, 0.5)
    assert e.value.code == "too_large", e.value
    assert "a command may be at most 65536 bytes" in e.value.message
    assert max(rec.samples) < REST  # the command did not arrive in any form
