"""Streaming at true rates: a client paced by the simulation's clock, real-time pacing."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import numpy as np
import pytest

from backends.sim import SimBackend
from gateway.client import Robot
from gateway.control.kinematics import ARM_IDX

from .sim_helpers import HOME_Q, move, recording, sim_gateway, sim_wait


@pytest.fixture(scope="module")
def realtime(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    """A robot paced at real time, so a client streams at true rates."""
    yield from sim_gateway(tmp_path_factory.mktemp("realtime"), speed=1.0)


@pytest.mark.parametrize("rate", [100, 500])
def test_streaming_tracks_a_sine(realtime: tuple[SimBackend, Robot], rate: int) -> None:
    backend, robot = realtime
    res = move(robot, "StartJointStreaming", "Primary")
    assert res.success
    base = HOME_Q[ARM_IDX["left"]]
    amp, freq, seconds = 0.2, 0.5, 2.0

    def command(t: float) -> np.ndarray:
        x = base.copy()
        x[0] += amp * math.sin(2 * math.pi * freq * t)
        return x

    with recording(backend, lambda r: (r.time, r.read()[1][6])) as rec:
        t0 = backend.robot.time
        n = int(seconds * rate)
        for k in range(n):
            while backend.robot.time < t0 + k / rate:  # pace by the simulation's clock
                time.sleep(0.0002)  # (a spin would hold the GIL from the control loop)
            robot.publish(
                "/control/streaming_command",
                {
                    "request_id": res.request_id,
                    "position": command(backend.robot.time - t0).tolist(),
                    "streaming_finished": k == n - 1,
                },
            )
        sim_wait(backend, 0.3)
    t = np.array([s[0] for s in rec.samples]) - t0
    q = np.array([s[1] for s in rec.samples]) - base[0]
    window = (t > 0.5) & (t < seconds - 0.1)  # past the start-up transient
    best = min(
        (
            float(
                np.sqrt(
                    np.mean((q[window] - amp * np.sin(2 * np.pi * freq * (t[window] - lag))) ** 2)
                )
            ),
            lag,
        )
        for lag in np.arange(0.0, 0.2, 0.002)
    )
    rms, lag = best
    # bounded: within 0.1 s, and then within 15 % of the amplitude (frames arrive with
    # the jitter of a client sharing two cores, and one interpreter, with the simulation;
    # on a quiet machine it is 5-8 %)
    assert lag < 0.1, f"lag {lag:.3f} s"
    assert rms < 0.15 * amp, f"rms error {rms:.4f} rad after a lag of {lag:.3f} s"
    assert backend.controller.active is None  # the last frame closed the stream
