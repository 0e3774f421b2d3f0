"""The streaming watchdog (issue 9, item 11): when a stream's client goes silent, the
robot holds by decelerating within the limits from where it is (ruling 7), instead of
travelling on to the last frame it received.

Driven on the controller and its Pinocchio plant, cycle by cycle (``tests/test_controller``'s
rig), so the numbers are exact and the test is fast.
"""

from __future__ import annotations

import numpy as np

from gateway.control.motions import Stream

from .test_controller import HOME_Q, LEFT, Rig


def test_a_silent_stream_decelerates_from_where_it_is() -> None:
    rig = Rig()
    ctl, dt = rig.ctl, rig.plant.dt
    opened = rig.finish(rig.goal("StartJointStreaming", "Primary"), 2)
    assert opened.success
    rid = opened.request_id
    j = LEFT[0]  # LEFT_J1: home -0.3 rad, range down to -3.1, 2.5 rad/s, 7.5 rad/s^2
    frame = HOME_Q[LEFT].copy()
    for k in range(50):  # 0.5 s of a steady 1 rad/s ramp at 100 Hz
        frame[0] = HOME_Q[j] - 0.01 * (k + 1)
        ctl.stream_frame(rid, frame.tolist(), False)
        rig.run(10)
    # The client's last words: a frame far ahead (a glitch), then silence.
    last = frame.copy()
    last[0] -= 1.5
    ctl.stream_frame(rid, last.tolist(), False)
    stream = ctl.goals.active
    assert isinstance(stream, Stream)
    at_watchdog: list[tuple[float, float]] = []
    acc: list[float] = []
    prev = [float(rig.plant.v[j])]

    def watch(q: np.ndarray, qd: np.ndarray, *_: object) -> None:
        if stream.closed and not at_watchdog:
            at_watchdog.append((float(q[j]), float(qd[j])))
        if at_watchdog:
            acc.append(abs(float(qd[j]) - prev[0]) / dt)
        prev[0] = float(qd[j])

    rig.watch = watch
    rig.run(round(0.5 / dt), until=lambda: bool(at_watchdog))
    assert stream.closed.startswith("watchdog"), stream.closed
    rig.run(round(2.0 / dt))
    q_w, v_w = at_watchdog[0]
    q_f = float(rig.plant.q[j])
    a_max = float(ctl.limits.acceleration[j])
    stopping = v_w * v_w / (2 * a_max)  # the least distance to stop from v_w
    assert abs(float(rig.plant.v[j])) < 1e-3, "the robot is at rest"
    assert abs(q_f - q_w) <= 1.5 * stopping + 0.02, (q_w, v_w, q_f, stopping)
    assert abs(q_f - last[0]) > 0.3, "it did not travel on to the last frame"
    assert max(acc) <= 1.1 * a_max, "it decelerated within the limits"
