"""A refused goal's reply echoes the goal_id the client sent and says why by code
(contract 1.2): clients tell a refusal from an unavailable endpoint without parsing."""

from __future__ import annotations

import msgspec
import pytest

from gateway.client import Robot
from gateway.server import Gateway
from gateway.transport import CODEC, GoalRejected
from gateway.transport.keys import action_key
from schemas import SendGoalResponse


def _send(robot: Robot, goal: dict[str, object], goal_id: str) -> SendGoalResponse:
    served, _ = robot.resolve("/control/move_robot")
    key = action_key(served, "send_goal", robot.node.namespace)
    req = {"goal_id": goal_id, "goal": msgspec.Raw(CODEC.encode(goal, "msgpack"))}
    return robot.node.query(key, SendGoalResponse, req, 5.0)


def test_a_refused_goal_echoes_its_id_and_gives_a_code(gateway: Gateway, robot: Robot) -> None:
    gid = "0123456789abcdef" * 2
    bad = _send(robot, {"type": "Fly", "motion_group": "Primary"}, gid)
    assert not bad.accepted and bad.goal_id == gid
    assert bad.code == "bad_enum" and bad.field == "goal.type"
    unavailable = _send(robot, {"type": "StopMove", "motion_group": "WholeBody"}, gid)
    assert not unavailable.accepted and unavailable.goal_id == gid
    assert unavailable.code == "unavailable" and "move_robot" in unavailable.message


def test_the_sdk_raises_the_code(gateway: Gateway, robot: Robot) -> None:
    with pytest.raises(GoalRejected) as exc:
        robot.send_goal("/control/move_robot", {"type": "StopMove", "motion_group": "WholeBody"})
    assert exc.value.code == "unavailable"
