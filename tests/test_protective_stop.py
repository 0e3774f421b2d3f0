"""A protective stop is whole-robot: a fault stops the base too, which refuses velocity
commands until ClearError, and the stop is reported on ``_gateway/events``."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest

from backends.sim import SimBackend
from gateway.client import Robot
from gateway.control.kinematics import ARM_IDX

from .conftest import wait_until
from .sim_helpers import HOME_Q, move, prop, sim_gateway, sim_until, sim_wait


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    yield from sim_gateway(tmp_path_factory.mktemp("stop"), speed=0)


def forward_speed(b: SimBackend) -> float:
    q, v = b.robot.data.qpos, b.robot.data.qvel
    w, x, y, z = q[3:7]
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return float(math.cos(yaw) * v[0] + math.sin(yaw) * v[1])


def drive(b: SimBackend, robot: Robot, seconds: float, vx: float) -> None:
    t_end = b.robot.time + seconds
    while b.robot.time < t_end:
        robot.publish("/control/cmd_vel", {"linear": {"x": vx}})
        sim_wait(b, 0.1)


def test_a_fault_stops_the_base_until_clear_error(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    seen: list[Any] = []
    events = robot.events(seen.append)
    drive(b, robot, 1.5, 0.3)
    assert forward_speed(b) == pytest.approx(0.3, abs=0.05)
    # a collision on the arm: the controller faults ...
    assert prop(robot, "SpeedRatio", "0.3").success
    goal = robot.send_goal(
        "/control/move_robot",
        {
            "type": "MoveJoint",
            "motion_group": "Primary",
            "target": (HOME_Q[ARM_IDX["left"]] + 0.5).tolist(),
        },
    )
    assert sim_until(b, lambda: b.controller.active is not None)
    b.robot.push("left_forearm", (0.0, -120.0, 0.0))
    robot.publish("/control/cmd_vel", {"linear": {"x": 0.3}})  # the client keeps driving
    res = goal.result(timeout=30).result
    b.robot.release()
    assert not res.success and "collision" in res.message
    # ... the event says so, where and how large ...
    assert wait_until(lambda: any(e.code == "protective_stop" for e in seen), timeout=10)
    stop = next(e for e in seen if e.code == "protective_stop")
    assert "collision" in stop.message and "Nm" in stop.message and "LEFT_J" in stop.message
    # ... the base stops although cmd_vel keeps coming, and each one is refused
    for _ in range(15):
        robot.publish("/control/cmd_vel", {"linear": {"x": 0.3}})
        sim_wait(b, 0.1)
    assert abs(forward_speed(b)) < 0.02
    assert wait_until(lambda: any(e.code == "robot_error" for e in seen), timeout=5), [
        (e.code, e.message[:30]) for e in seen
    ]
    refused = next(e for e in seen if e.code == "robot_error")
    assert "ClearError" in refused.message and "cmd_vel" in refused.message
    # ClearError: the base drives again
    assert prop(robot, "ClearError").success
    sim_wait(b, 0.05)
    drive(b, robot, 1.5, 0.3)
    assert forward_speed(b) == pytest.approx(0.3, abs=0.05)
    assert prop(robot, "SpeedRatio", "1").success
    assert move(robot, "MoveJoint", "Primary", HOME_Q[ARM_IDX["left"]].tolist()).success
    events.close()
