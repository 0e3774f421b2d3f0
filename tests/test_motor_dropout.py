"""``_sim/motor_dropout``: the sim drops a motor out of EtherCAT OP, so a client can test
its handling of status Init, a non-OP motor, error code 30 and the recovery."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from backends.sim import SimBackend
from gateway.client import Robot
from gateway.control.kinematics import ARM_IDX
from gateway.transport import ServiceError
from gateway.transport.keys import key_of
from schemas import JOINT_NAMES, Event
from schemas.protocol import SimReply

from .conftest import wait_until
from .sim_helpers import HOME_Q, move, prop, sim_gateway, sim_until, sim_wait

J4 = JOINT_NAMES.index("LEFT_J4")


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    yield from sim_gateway(tmp_path_factory.mktemp("dropout"), speed=0)


def dropout(robot: Robot, joint: str, seconds: float) -> SimReply:
    key = key_of("_sim/motor_dropout", robot.node.namespace)
    return robot.node.query(key, SimReply, {"joint": joint, "seconds": seconds}, 5.0)


def test_a_motor_drop_out_and_its_recovery(sim: tuple[SimBackend, Robot]) -> None:
    b, robot = sim
    assert prop(robot, "SpeedRatio", "0.2").success
    goal = robot.send_goal(
        "/control/move_robot",
        {
            "type": "MoveJoint",
            "motion_group": "Primary",
            "target": (HOME_Q[ARM_IDX["left"]] + 0.4).tolist(),
        },
    )
    seen: list[Event] = []
    events = robot.events(seen.append)
    assert sim_until(b, lambda: b.controller.active is not None)
    # 3 s of robot time: long enough for the refusals below on a fast machine
    assert dropout(robot, "LEFT_J4", 3.0).success
    res = goal.result(timeout=30)
    assert not res.result.success and "motor drop-out" in res.result.message
    assert res.status == 6  # ABORTED
    st = robot.next("/feedback/robot_server_state", timeout=5, where=lambda s: s.status == "Init")
    assert st.motor_status[J4] != "OP" and st.motor_error_code[J4] == 30
    assert all(s == "OP" for k, s in enumerate(st.motor_status) if k != J4)
    refused = move(robot, "MoveJoint", "Primary", HOME_Q[ARM_IDX["left"]].tolist())
    assert not refused.success and "Init" in refused.message and "LEFT_J4" in refused.message
    # the record says how it ends (by itself), not ClearError (issue 22.5)
    assert wait_until(lambda: any(e.code == "protective_stop" for e in seen), 10), seen
    stop = next(e for e in seen if e.code == "protective_stop")
    assert "by itself" in stop.message and "ClearError" not in stop.message.split("(by")[0]
    # the whole robot holds: a hand command is refused like the base's, saying why
    robot.publish("/control/hand/left", {"name": ["INDEX MCP"], "mode": 0, "value": [80.0]})
    robot.publish("/control/cmd_vel", {"linear": {"x": 0.2}})
    for where in ("/control_sim/hand/left", "/control/cmd_vel"):
        assert wait_until(lambda w=where: any(e.source == w for e in seen), 10), (where, seen)
        ev = next(e for e in seen if e.source == where)
        assert ev.code == "robot_init" and "LEFT_J4" in ev.message, ev
        assert "by itself" in ev.message and "()" not in ev.message, ev
    events.close()
    q0 = b.robot.read()[1].copy()
    sim_wait(b, 0.3)
    assert np.max(np.abs(b.robot.read()[1] - q0)) < 0.01  # the brakes hold every joint
    # back in OP by itself: Idle, the codes clear, and it moves again
    st = robot.next("/feedback/robot_server_state", timeout=20, where=lambda s: s.status == "Idle")
    assert st.motor_status == ["OP"] * 20 and st.motor_error_code == [0] * 20
    assert prop(robot, "SpeedRatio", "1").success
    assert move(robot, "MoveJoint", "Primary", HOME_Q[ARM_IDX["left"]].tolist()).success


def test_a_bad_drop_out_request_is_refused(sim: tuple[SimBackend, Robot]) -> None:
    _, robot = sim
    with pytest.raises(ServiceError) as exc:
        dropout(robot, "ELBOW", 1.0)
    assert exc.value.code == "unknown_name" and exc.value.field == "joint"
    with pytest.raises(ServiceError) as exc:
        dropout(robot, "LEFT_J4", 0.0)
    assert exc.value.code == "out_of_range"
