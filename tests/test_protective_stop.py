"""A protective stop is whole-robot: a fault stops the base too, which refuses velocity
commands until ClearError, and the stop is reported on ``_gateway/events``."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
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


def place(b: SimBackend, x: float, y: float, yaw: float) -> None:
    """Put the base at (x, y, yaw) in the room, at rest (done in the loop's thread)."""
    done: list[bool] = []

    def hook(r: Any) -> None:
        if not done:
            d = r.data
            d.qpos[0:7] = [x, y, d.qpos[2], math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
            d.qvel[0:6] = 0.0
            done.append(True)

    b.on_cycle(hook)
    assert sim_until(b, lambda: bool(done), seconds=1)
    b._hooks.remove(hook)
    sim_wait(b, 0.3)


def test_legal_base_commands_never_trip_a_protective_stop(
    room: tuple[SimBackend, Robot],
) -> None:
    """Braking, turning and reversing accelerate the base: the momentum observer takes
    the base's acceleration as gravity, so the torso's inertia is not a collision."""
    b, robot = room
    place(b, -0.5, -1.2, 0.0)  # the path below stays 1 m clear of walls and furniture
    seen: list[Any] = []
    events = robot.events(seen.append)
    peak, path = [0.0], []

    def watch(r: Any) -> None:
        peak[0] = max(peak[0], *np.abs(b.controller.safety.observer.r))
        path.append(r.data.qpos[:2].copy())

    b.on_cycle(watch)
    twists = [(0.0, 0.8, 1.0), (0.5, 0.8, 2.0), (0.5, -0.8, 2.0), (-0.5, 0.0, 1.0)]
    twists += [(0.8, 1.0, 2.0), (-0.5, 0.0, 1.0), (0.8, 1.0, 1.0), (0.0, 0.0, 1.0)]
    for vx, wz, seconds in twists:
        t_end = b.robot.time + seconds
        while b.robot.time < t_end:
            robot.publish("/control/cmd_vel", {"linear": {"x": vx}, "angular": {"z": wz}})
            sim_wait(b, 0.05)
        assert b.controller.error == "", (vx, wz, b.controller.error)
    b._hooks.remove(watch)
    assert not any(e.code == "protective_stop" for e in seen), [e.message for e in seen]
    assert peak[0] < 20.0  # Nm: well under the 40 Nm on ANKLE a collision takes
    # it did drive, and stayed clear of the walls (y = +-3, x = -3): the path depends on
    # when each command arrives (the sim runs as fast as it can), so the bound keeps the
    # base's 0.35 m footprint plus the arms' 0.3 m off a wall, not a fixed path
    xy = np.array(path)
    assert np.ptp(xy, axis=0).max() > 1.0, np.ptp(xy, axis=0)
    assert np.abs(xy[:, 1]).max() < 2.3 and xy[:, 0].min() > -2.3, (xy.min(0), xy.max(0))
    events.close()


def test_driving_into_the_table_is_a_protective_stop(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    place(b, 1.8, 0.2, math.pi / 2)  # facing the table's edge at y = 1.0
    seen: list[Any] = []
    events = robot.events(seen.append)
    t_end = b.robot.time + 4.0
    while b.robot.time < t_end and not any(e.code == "protective_stop" for e in seen):
        robot.publish("/control/cmd_vel", {"linear": {"x": 0.4}})
        sim_wait(b, 0.1)
    assert wait_until(lambda: any(e.code == "protective_stop" for e in seen), timeout=10)
    stop = next(e for e in seen if e.code == "protective_stop")
    assert "collision" in stop.message and "Nm" in stop.message
    assert float(b.robot.data.qpos[1]) < 1.0  # stopped at the edge, not pushed through
    assert prop(robot, "ClearError").success
    place(b, 0.0, 0.0, 0.0)
    events.close()
