"""What a ROS client written for the real robot sees through the bridge: StopMove as the
ROS default goal, and refusals under one rule (rulings 24 and 25).

DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) in a domain of this
test run's own.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402

from gateway.client import Robot, connect  # noqa: E402

from .conftest import GatewayProcess, wait_until  # noqa: E402
from .ros2_helpers import BridgeProcess, call, ros_node, sim_and_bridge, spin_until  # noqa: E402
from .sim_helpers import prop  # noqa: E402
from .stopping import (  # noqa: E402
    BOTH_ARMS_FAR,
    JointSamples,
    check_arms_stopped,
    settle_time,
)

#: slow enough that both arms still move when the ROS stop arrives (speed 2 sim)
SPEED_RATIO = 0.3


@pytest.fixture(scope="module")
def ros() -> Iterator[Node]:
    with ros_node("robot_gateway_fidelity") as node:
        yield node


@pytest.fixture(scope="module")
def stack(
    tmp_path_factory: pytest.TempPathFactory, ros2_interfaces: Path
) -> Iterator[tuple[GatewayProcess, BridgeProcess, Robot]]:
    with (
        sim_and_bridge(tmp_path_factory.mktemp("ros2fid")) as (gw, br),
        connect(gw.locator, timeout=30) as robot,
    ):
        yield gw, br, robot


def send(ros: Node, client: Any, goal: Any) -> Any:
    fut = client.send_goal_async(goal)
    assert spin_until(ros, fut.done, 30), "no answer to the goal"
    return fut.result()


def result_of(ros: Node, handle: Any, timeout: float = 60) -> Any:
    res = handle.get_result_async()
    assert spin_until(ros, res.done, timeout), "no result"
    return res.result()


def test_the_ros_default_stop_move_goal_stops_both_arms(ros: Node, stack: Any) -> None:
    """``MoveRobot.Goal(type="StopMove")`` leaves ``motion_group`` at ROS's default ""
    (ruling 24): accepted, and both arms come to rest within the deceleration the
    joint limits allow."""
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from robot_interfaces.action import MoveRobot

    from schemas import GoalStatusArray

    _, _, robot = stack
    client = ActionClient(ros, MoveRobot, "/control/move_robot_sim")
    joints = JointSamples(robot)
    # the gateway's own record of when it accepted each goal (its clock: the robot's):
    # the stop is timed from there, not from when this process sent it through ROS
    # and the bridge (0.4 s more of the robot's time in a loaded suite run)
    accepted: dict[str, float] = {}

    def on_status(msg: GoalStatusArray) -> None:
        for g in msg.status_list:
            accepted.setdefault(g.goal_id, g.stamp.sec + 1e-9 * g.stamp.nanosec)

    status = robot.node.subscribe(
        robot.node.key(robot.resolve("/control/move_robot")[0]) + "/_action/status",
        GoalStatusArray,
        on_status,
    )
    try:
        assert client.wait_for_server(timeout_sec=30)
        assert prop(robot, "SpeedRatio", str(SPEED_RATIO)).success
        assert prop(robot, "SafeLevel", "0.5").success
        move = MoveRobot.Goal(type="MoveJoint", motion_group="BothArms", target=BOTH_ARMS_FAR)
        running = send(ros, client, move)
        assert running.accepted
        assert spin_until(ros, joints.both_arms_moving, 30), joints.samples[-1:]
        stop_goal = MoveRobot.Goal(type="StopMove")
        assert stop_goal.motion_group == ""  # what a ROS client sends without thinking
        before = set(accepted)
        t_sent = joints.now
        stop = send(ros, client, stop_goal)
        assert stop.accepted
        assert wait_until(lambda: bool(set(accepted) - before), 30), accepted
        t_stop = min(accepted[g] for g in set(accepted) - before)
        assert t_sent - 0.01 <= t_stop < t_sent + 5.0, (t_sent, t_stop)  # the robot's clock
        r = result_of(ros, stop)
        assert r.status == GoalStatus.STATUS_SUCCEEDED and r.result.success
        moved = result_of(ros, running)
        assert moved.status == GoalStatus.STATUS_ABORTED and not moved.result.success
        t_end = t_stop + settle_time(SPEED_RATIO)
        assert wait_until(lambda: joints.now > t_end, 60)
        took = check_arms_stopped(joints.samples, t_stop, SPEED_RATIO)
        print(f"both arms at rest {took} s of robot time after the ROS StopMove was accepted")
    finally:
        status.undeclare()  # type: ignore[no-untyped-call]  # zenoh stub
        joints.close()
        client.destroy()
        prop(robot, "SpeedRatio", "1")


def test_a_property_refused_by_the_robots_state_takes_no_id_on_ros_and_zenoh(
    ros: Node, stack: Any
) -> None:
    """Ruling 25: TcpPrimary while a motion runs: ``request_id`` 0 on ROS (its only
    field) and on Zenoh (with ``success = false`` and the reason); ROS cannot say why,
    so the bridge records it on ``_gateway/events``; ``latest_errordrop_id`` does not
    move; the next accepted request takes the next id."""
    from robot_interfaces.srv import SetProperty

    _, _, robot = stack
    name = "/control/set_property_sim"
    got: list[Any] = []
    events = robot.events(got.append)
    ok = call(ros, SetProperty, name, SetProperty.Request(property_type="SpeedRatio", value="0.3"))
    assert ok.request_id >= 1
    running = robot.send_goal(
        "/control/move_robot",
        {"type": "MoveJoint", "motion_group": "BothArms", "target": list(BOTH_ARMS_FAR)},
    )
    try:
        assert wait_until(lambda: robot.state.status == "Running", 30), robot.state
        before = robot.next("/feedback/robot_server_state", timeout=10)
        tcp = "0, 0, 0.1, 1, 0, 0, 0"
        via_ros = call(
            ros, SetProperty, name, SetProperty.Request(property_type="TcpPrimary", value=tcp)
        )
        via_zenoh = prop(robot, "TcpPrimary", tcp)
        assert via_ros.request_id == 0
        assert (via_zenoh.request_id, via_zenoh.success) == (0, False)
        assert "while a motion runs" in via_zenoh.message
        assert wait_until(lambda: any(e.source == name for e in got), 10), got
        ev = next(e for e in got if e.source == name)
        assert ev.level == "warning" and "while a motion runs" in ev.message
        after = robot.next("/feedback/robot_server_state", timeout=10)
        assert after.latest_errordrop_id == before.latest_errordrop_id
    finally:
        robot.stop()
        running.result(timeout=30)
        events.close()
    again = call(ros, SetProperty, name, SetProperty.Request(property_type="SpeedRatio", value="1"))
    # the motion and StopMove took the two ids after ``ok``; the refusals took none
    assert again.request_id == ok.request_id + 3, (ok, again)


def test_an_empty_service_refusal_is_an_event(ros: Node, stack: Any) -> None:
    """/save_charging_pose is std_srvs/Empty: ROS 2 services have no error status, so a
    refusal (here: docking is not running in this mode, or the robot is not localized)
    is the bridge's warning on ``_gateway/events``, as Zenoh's reply says it."""
    from std_srvs.srv import Empty

    _, _, robot = stack
    got: list[Any] = []
    events = robot.events(got.append)
    try:
        try:
            z = robot.call("/save_charging_pose", {})
            refused_on_zenoh = not z.success
            why = z.message
        except Exception as e:  # reply_err: unavailable in this mode
            refused_on_zenoh, why = True, str(e)
        assert refused_on_zenoh, "the sim saved a charging pose: pick a state that refuses"
        assert call(ros, Empty, "/save_charging_pose", Empty.Request()) is not None
        assert wait_until(lambda: any(e.source == "/save_charging_pose" for e in got), 10), got
        ev = next(e for e in got if e.source == "/save_charging_pose")
        assert ev.level == "warning" and ev.message.split(" (the ROS")[0] in why, (ev, why)
    finally:
        events.close()
