"""The controller core on a second plant: the Pinocchio-integrated robot, served on Zenoh.

The same :class:`gateway.control.core.RobotCore` as the MuJoCo backend, over
:class:`backends.pinocchio.PinocchioPlant` (no MuJoCo), answers move_robot,
set_property, joint_position and streams through a real gateway and client.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backends.pinocchio import PinocchioBackend, PinocchioPlant, PlantError
from gateway.client import Robot, connect
from gateway.control.kinematics import ARM_IDX
from gateway.server import Gateway
from schemas import STATUS_ABORTED, STATUS_CANCELED, STATUS_SUCCEEDED

from .conftest import free_port, locator, wait_until
from .sim_helpers import HOME_Q, move, prop, sim_wait

LEFT = ARM_IDX["left"]


@pytest.fixture(scope="module")
def pin_robot(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[PinocchioBackend, Robot]]:
    port = free_port()
    b = PinocchioBackend(speed=1.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=Path(tmp_path_factory.mktemp("pin")))
    try:
        with connect(locator(port), timeout=20) as robot:
            yield b, robot
    finally:
        gw.close()


def test_info_names_the_backend_and_what_it_serves(
    pin_robot: tuple[PinocchioBackend, Robot],
) -> None:
    _, robot = pin_robot
    assert robot.info.backend == "pinocchio"
    available = {e.plain_name for e in robot.info.endpoints if e.available}
    assert "/control/move_robot" in available and "/feedback/joint" in available
    assert "/control/cmd_vel" not in available  # no base on this plant


def test_move_joint_over_zenoh_reaches_the_target(
    pin_robot: tuple[PinocchioBackend, Robot],
) -> None:
    _, robot = pin_robot
    target = HOME_Q[LEFT].copy()
    target[0] += 0.3
    target[3] += 0.2
    res = move(robot, "MoveJoint", "Primary", target.tolist())
    assert res.success, res.message
    assert res.request_id > 0
    js = robot.next("/feedback/joint", timeout=5)
    q = np.asarray(js.position)
    assert np.max(np.abs(q[LEFT] - target)) < 5e-3
    state = robot.next("/feedback/robot_server_state", timeout=5)
    assert state.latest_finished_id >= res.request_id
    assert state.status in ("Idle", "Running")
    # and back home, the next request id
    back = move(robot, "MoveJoint", "Primary", HOME_Q[LEFT].tolist())
    assert back.success and back.request_id > res.request_id


def test_set_property_takes_ids_and_refuses_bad_moments(
    pin_robot: tuple[PinocchioBackend, Robot],
) -> None:
    backend, robot = pin_robot
    a = prop(robot, "SpeedRatio", "0.5")
    assert a.success, a.message
    b = prop(robot, "SpeedRatio", "1.0")
    assert b.success and b.request_id > a.request_id
    assert backend.controller.speed_ratio == 1.0
    # sleep: a motion is refused, and nothing moves
    assert prop(robot, "EnableSleep", "1").success
    wait_until(lambda: backend.controller.mode == "sleep", timeout=5)
    q0 = backend.robot.q.copy()
    res = move(robot, "MoveJoint", "Primary", (HOME_Q[LEFT] + 0.2).tolist())
    assert not res.success and "sleeps" in res.message
    assert np.array_equal(backend.robot.q, q0)
    assert prop(robot, "EnableSleep", "0").success
    wait_until(lambda: backend.controller.mode == "position", timeout=5)


def test_a_joint_stream_over_zenoh_moves_the_arm(
    pin_robot: tuple[PinocchioBackend, Robot],
) -> None:
    backend, robot = pin_robot
    res = move(robot, "StartJointStreaming", "Primary")
    assert res.success, res.message
    base = HOME_Q[LEFT]
    rate, n = 100, 80
    t0 = backend.robot.time
    for k in range(n):
        while backend.robot.time < t0 + k / rate:  # pace by the plant's clock
            time.sleep(0.0005)
        x = base.copy()
        x[0] += 0.15 * math.sin(math.pi * k / (2 * (n - 1)))  # to +0.15 rad, ending there
        robot.publish(
            "/control/streaming_command",
            {
                "request_id": res.request_id,
                "position": x.tolist(),
                "streaming_finished": k == n - 1,
            },
        )
    assert wait_until(lambda: backend.controller.active is None, timeout=10)
    sim_wait(backend, 0.5)  # come to rest at the last frame
    assert abs(backend.robot.q[LEFT[0]] - (base[0] + 0.15)) < 5e-3
    assert move(robot, "MoveJoint", "Primary", base.tolist()).success


def test_the_plant_checks_its_arguments() -> None:
    b = PinocchioBackend(speed=0)
    model = b.robot.model
    with pytest.raises(PlantError, match="dt must be"):
        PinocchioPlant(model, HOME_Q, dt=0.5)
    with pytest.raises(PlantError, match="takes 20 positions"):
        PinocchioPlant(model, HOME_Q[:5])
    with pytest.raises(PlantError, match="within the joints' ranges"):
        PinocchioPlant(model, HOME_Q + 10.0)


def test_goal_outcomes_follow_ruling_22(pin_robot: tuple[PinocchioBackend, Robot]) -> None:
    """SUCCEEDED only with success = true; a refused, stopped or dropped motion ends
    ABORTED with the reason; a cancel ends CANCELED and its last feedback says so."""
    backend, robot = pin_robot
    goal = {"type": "MoveJoint", "motion_group": "Primary"}
    ok = robot.action("/control/move_robot", {**goal, "target": HOME_Q[LEFT].tolist()})
    assert ok.status == STATUS_SUCCEEDED and ok.result.success
    beyond = (HOME_Q[LEFT] + np.array([0, 0, 0, 2.0, 0, 0, 0])).tolist()  # J4 out of range
    refused = robot.action("/control/move_robot", {**goal, "target": beyond})
    assert refused.status == STATUS_ABORTED and not refused.result.success
    assert "LEFT_J4" in refused.result.message
    assert prop(robot, "SpeedRatio", "0.2").success
    far = robot.send_goal("/control/move_robot", {**goal, "target": left_offset(0.8)})
    queued = robot.send_goal("/control/move_robot", {**goal, "target": HOME_Q[LEFT].tolist()})
    wait_until(lambda: backend.controller.active is not None, timeout=10)
    stop = robot.action("/control/move_robot", {"type": "StopMove", "motion_group": "WholeBody"})
    assert stop.status == STATUS_SUCCEEDED
    for g in (far, queued):
        r = g.result(timeout=30)
        assert r.status == STATUS_ABORTED and "StopMove" in r.result.message
    fb: list[Any] = []
    canceled = robot.send_goal(
        "/control/move_robot", {**goal, "target": left_offset(0.8)}, on_feedback=fb.append
    )
    wait_until(lambda: backend.controller.active is not None, timeout=10)
    canceled.cancel()
    r = canceled.result(timeout=30)
    assert r.status == STATUS_CANCELED and not r.result.success
    assert wait_until(lambda: bool(fb) and fb[-1].state == "canceled", timeout=5)
    assert prop(robot, "SpeedRatio", "1.0").success
    assert move(robot, "MoveJoint", "Primary", HOME_Q[LEFT].tolist()).success


def left_offset(d: float) -> list[float]:
    x = HOME_Q[LEFT].copy()
    x[0] += d
    return x.tolist()


def test_a_gateway_closed_mid_motion_ends_the_goal(tmp_path: Path) -> None:
    """Closing the gateway while a motion runs ends its goal (ABORTED, if anyone still
    asks), so no goal thread is left waiting for a loop that has stopped: the process
    exits instead of joining that thread for ever at interpreter exit."""
    import threading

    def goal_threads() -> list[threading.Thread]:
        return [t for t in threading.enumerate() if t.name.startswith("rgw-goal")]

    before = set(goal_threads())
    port = free_port()
    b = PinocchioBackend(speed=1.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path)
    try:
        with connect(locator(port), timeout=20) as robot:
            assert prop(robot, "SpeedRatio", "0.05").success
            target = HOME_Q[LEFT].copy()
            target[0] += 1.0
            g = robot.send_goal(
                "/control/move_robot",
                {"type": "MoveJoint", "motion_group": "Primary", "target": target.tolist()},
            )
            assert wait_until(lambda: g.inner.status == 2, 10)  # EXECUTING
            gw.close()
    finally:
        gw.close()

    def left_behind() -> list[threading.Thread]:
        return [t for t in goal_threads() if t not in before and t.is_alive()]

    assert wait_until(lambda: not left_behind(), 5), left_behind()
