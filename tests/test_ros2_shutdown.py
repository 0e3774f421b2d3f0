"""The bridge's end: every ROS goal it carries ends with it.

SIGINT (or SIGTERM) while a ROS MoveJoint runs: the bridge cancels the goal on the
gateway (the arms stop), the ROS client gets a result (ABORTED, the reason in the
bridge's log) within a second, and the bridge exits 0 within two. SIGKILL: the bridge's
dead-man token vanishes with it and the gateway stops what it carried (docs/wire.md,
"Dead-man").
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402

from gateway.client import Robot, connect  # noqa: E402
from gateway.robot import HOME  # noqa: E402

from .conftest import GatewayProcess, free_port, wait_until  # noqa: E402
from .ros2_helpers import BridgeProcess, ros_node, spin_until  # noqa: E402
from .sim_helpers import prop  # noqa: E402
from .stopping import (  # noqa: E402
    BOTH_ARMS_FAR,
    JointSamples,
    check_arms_stopped,
    settle_time,
)

#: slow, so that the motion lasts seconds of robot time
SPEED_RATIO = 0.1
HOME_ARMS = [HOME[f"{side}_J{k}"] for side in ("LEFT", "RIGHT") for k in range(1, 8)]


#: A ROS domain of this module's alone (the others' are 1-200): a ROS client here must
#: see only the bridge the test signals. In two full runs in a row the signalled goal
#: ended SUCCEEDED, as if its result came from another server of
#: /control/move_robot_sim on the domain the plain ROS modules share; alone it passed.
DOMAIN = 201 + os.getpid() % 30


@pytest.fixture(scope="module", autouse=True)
def own_domain() -> Iterator[None]:
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(DOMAIN)  # read by rclpy.init and the bridge's env
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID")
        else:
            os.environ["ROS_DOMAIN_ID"] = old


@pytest.fixture(scope="module")
def ros(own_domain: None) -> Iterator[Node]:
    with ros_node("robot_gateway_shutdown") as node:
        yield node


@pytest.fixture(scope="module")
def sim(
    tmp_path_factory: pytest.TempPathFactory, ros2_interfaces: Path
) -> Iterator[tuple[GatewayProcess, Robot]]:
    gw = GatewayProcess(free_port(), tmp_path_factory.mktemp("ros2end"), command="sim")
    try:
        gw.wait_ready(timeout=90)
        with connect(gw.locator, timeout=30) as robot:
            yield gw, robot
    finally:
        gw.stop()


@pytest.fixture
def bridge(sim: tuple[GatewayProcess, Robot], tmp_path: Path) -> Iterator[BridgeProcess]:
    gw, robot = sim
    br = BridgeProcess(gw.locator, tmp_path / "bridge.log")
    try:
        br.wait_ready(timeout=90)
        yield br
    finally:
        br.stop()
        robot.stop()  # whatever the test left running


def start_move(ros: Node, robot: Robot, joints: JointSamples) -> tuple[Any, Any]:
    """A ROS MoveJoint of both arms, running: (the ActionClient, the goal handle)."""
    from rclpy.action import ActionClient
    from robot_interfaces.action import MoveRobot

    # from home, at full speed, whatever the test before left
    assert prop(robot, "SpeedRatio", "1").success
    assert prop(robot, "SafeLevel", "0.5").success
    home = {"type": "MoveJoint", "motion_group": "BothArms", "target": list(HOME_ARMS)}
    assert robot.action("/control/move_robot", home, timeout=60).result.success
    assert prop(robot, "SpeedRatio", str(SPEED_RATIO)).success
    client = ActionClient(ros, MoveRobot, "/control/move_robot_sim")
    assert client.wait_for_server(timeout_sec=30)
    fut = client.send_goal_async(
        MoveRobot.Goal(type="MoveJoint", motion_group="BothArms", target=BOTH_ARMS_FAR)
    )
    assert spin_until(ros, fut.done, 30) and fut.result().accepted
    assert spin_until(ros, lambda: joints.both_arms_moving(0.1), 30), joints.samples[-1:]
    return client, fut.result()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_ros_goal_and_the_bridge(
    ros: Node, sim: tuple[GatewayProcess, Robot], bridge: BridgeProcess, sig: signal.Signals
) -> None:
    from action_msgs.msg import GoalStatus

    _, robot = sim
    joints = JointSamples(robot)
    client, handle = start_move(ros, robot, joints)
    try:
        result = handle.get_result_async()
        t_robot = joints.now
        t0 = time.monotonic()
        os.kill(bridge.proc.pid, sig)  # only the process this test started
        assert spin_until(ros, result.done, 10), "the ROS client got no result"
        t_result = time.monotonic() - t0
        r = result.result()
        assert r.status in (GoalStatus.STATUS_ABORTED, GoalStatus.STATUS_CANCELED), r
        assert not r.result.success
        rc = bridge.proc.wait(timeout=10)
        t_exit = time.monotonic() - t0
        load = os.getloadavg()[0]
        print(
            f"{sig.name}: ROS result {t_result:.3f} s, bridge exit {t_exit:.3f} s (load {load:.1f})"
        )
        assert rc == 0, bridge.log_path.read_text()
        # the promise: a result within 1 s, the process gone within 2 s, on a machine
        # with a core to spare; on one loaded beyond its cores every thread's turn comes
        # that much later, so the bounds stretch by the load per core
        stretch = max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
        assert t_result < 1.0 * stretch, (t_result, stretch)
        assert t_exit < 2.0 * stretch, (t_exit, stretch)
        log = bridge.log_path.read_text()
        assert f"the bridge is shutting down ({sig.name})" in log, log
        # the Zenoh goal was canceled: the arms stop within the limits' deceleration
        t_end = t_robot + settle_time(SPEED_RATIO)
        assert wait_until(lambda: joints.now > t_end, 60)
        took = check_arms_stopped(joints.samples, t_robot, SPEED_RATIO)
        print(f"both arms at rest {took} s of robot time after {sig.name}")
        assert robot.state.status != "Running", robot.state
    finally:
        joints.close()
        client.destroy()


def test_a_killed_bridge_stops_what_it_carried(
    ros: Node, sim: tuple[GatewayProcess, Robot], bridge: BridgeProcess
) -> None:
    """SIGKILL: no goal can be ended by the bridge; its dead-man token vanishes and the
    gateway stops the motion (``client_lost``)."""
    _, robot = sim
    got: list[Any] = []
    events = robot.events(got.append)
    joints = JointSamples(robot)
    client, _ = start_move(ros, robot, joints)
    try:
        t_robot = joints.now
        bridge.proc.kill()  # only the process this test started
        bridge.proc.wait(timeout=10)
        assert wait_until(lambda: any(e.code == "client_lost" for e in got), 10), got
        t_end = t_robot + settle_time(SPEED_RATIO) + 0.5
        assert wait_until(lambda: joints.now > t_end, 60)
        # the lost token is seen within tens of milliseconds (the killed process's TCP
        # connection closes); half a second of robot time for that on a loaded machine
        took = check_arms_stopped(joints.samples, t_robot, SPEED_RATIO, slack=0.5)
        print(f"both arms at rest {took} s of robot time after SIGKILL")
    finally:
        events.close()
        joints.close()
        client.destroy()
