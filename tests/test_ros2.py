"""The rclpy bridge with a real rclpy: ROS 2 nodes see the gateway's endpoints.

DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) in a domain of this
test run's own, so that runs side by side do not meet.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Empty, Trigger  # noqa: E402

import schemas as S  # noqa: E402
from gateway.client import connect  # noqa: E402

from .conftest import GatewayProcess, free_port  # noqa: E402
from .ros2_helpers import (  # noqa: E402
    BridgeProcess,
    call,
    expected_ros,
    ros_builtins,
    ros_node,
    same,
    sim_and_bridge,
    spin_until,
)


@pytest.fixture(scope="module")
def ros() -> Iterator[Node]:
    with ros_node("robot_gateway_test") as node:
        yield node


@pytest.fixture(scope="module")
def stack(
    tmp_path_factory: pytest.TempPathFactory, ros2_interfaces: Path
) -> Iterator[tuple[GatewayProcess, BridgeProcess]]:
    with sim_and_bridge(tmp_path_factory.mktemp("ros2")) as both:
        yield both


def test_joint_feedback_and_control(ros: Node, stack: Any) -> None:
    got: list[JointState] = []
    sub = ros.create_subscription(JointState, "/feedback/joint_sim", got.append, 10)
    pub = ros.create_publisher(JointState, "/control/joint_position_sim", 10)
    try:
        assert spin_until(ros, lambda: got)
        assert list(got[-1].name) == list(S.JOINT_NAMES)
        assert len(got[-1].position) == 20
        target = JointState(name=["NECK1"], position=[0.4])

        def there() -> bool:
            pub.publish(target)  # until DDS has matched the bridge's subscription
            return abs(got[-1].position[4] - 0.4) < 1e-3

        assert spin_until(ros, there, timeout=30)
    finally:
        ros.destroy_subscription(sub)
        ros.destroy_publisher(pub)


def test_trigger_and_empty_services_answer(ros: Node, stack: Any) -> None:
    r = call(ros, Trigger, "/mapping_node/start_mapping", Trigger.Request())
    # the simulator has no mapping yet: the gateway's reply_err, readable in ROS
    assert r.success is False and r.message.startswith("[unavailable]")
    assert "/mapping_node/start_mapping" in r.message
    assert call(ros, Empty, "/save_charging_pose", Empty.Request()) is not None


def test_parity_of_errors_between_ros_and_zenoh(ros: Node, stack: Any) -> None:
    """The same bad command through ROS and through Zenoh gets the same refusal."""
    gw, _ = stack
    with connect(gw.locator) as robot:
        events = robot.events()
        bad = {"name": ["NECK1", "ELBOW"], "position": [0.1, 0.2]}
        robot.node.publisher("/control/joint_position_sim", "command").put(bad)
        deadline = time.monotonic() + 10
        while events.count < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        via_zenoh = events.latest()
        pub = ros.create_publisher(JointState, "/control/joint_position_sim", 10)
        try:
            msg = JointState(name=["NECK1", "ELBOW"], position=[0.1, 0.2])

            def refused_again() -> bool:
                pub.publish(msg)
                return events.count >= 2

            assert spin_until(ros, refused_again, timeout=30)
        finally:
            ros.destroy_publisher(pub)
        via_ros = events.latest()
    assert via_zenoh is not None and via_ros is not None
    assert (via_ros.code, via_ros.field, via_ros.message) == (
        via_zenoh.code,
        via_zenoh.field,
        via_zenoh.message,
    )
    assert via_ros.field == "name[1]" and "ELBOW" in via_ros.message


def test_clock_from_the_simulator(ros: Node, stack: Any) -> None:
    from rosgraph_msgs.msg import Clock

    got: list[Any] = []
    sub = ros.create_subscription(Clock, "/clock", got.append, 10)
    try:
        assert spin_until(ros, lambda: len(got) >= 2)
        assert (got[-1].clock.sec, got[-1].clock.nanosec) > (got[0].clock.sec, got[0].clock.nanosec)
    finally:
        ros.destroy_subscription(sub)


def test_bridge_serves_everything(stack: Any) -> None:
    """With the interface packages installed, nothing is left out."""
    _, br = stack
    log = br.log_path.read_text()
    assert "not bridged" not in log
    assert "endpoints bridged, 0 not" in log


def test_survives_restarts(ros: Node, tmp_path: Path) -> None:
    """The bridge survives the gateway restarting; the gateway survives the bridge dying."""
    port = free_port()
    gw = GatewayProcess(port, tmp_path, "--speed", "2", command="sim")
    gw.wait_ready(timeout=60)
    br = BridgeProcess(gw.locator, tmp_path / "bridge.log")
    got: list[JointState] = []
    sub = ros.create_subscription(JointState, "/feedback/joint_sim", got.append, 10)
    try:
        br.wait_ready()
        assert spin_until(ros, lambda: got)
        gw.stop()
        gw = GatewayProcess(port, tmp_path, "--speed", "2", command="sim")
        gw.wait_ready(timeout=60)
        got.clear()
        assert spin_until(ros, lambda: got, timeout=30), "no joints after the restart"
        assert br.proc.poll() is None
        br.proc.kill()  # the bridge dies
        br.proc.wait()
        with connect(gw.locator, timeout=10) as robot:
            assert robot.next("/feedback/joint", timeout=10).name == list(S.JOINT_NAMES)
    finally:
        ros.destroy_subscription(sub)
        br.stop()
        gw.stop()


# --- actions through the bridge ------------------------------------------------------
# The robot's own action types need their interface packages built (colcon); the
# bridge's action path is the same for every type, so it is exercised here with a
# standard one, test_msgs/action/Fibonacci, served by a gateway-side ActionServer.


class FibGoal(S.Strict):
    order: int = 0


class FibSequence(S.Lenient):
    sequence: list[int] = msgspec.field(default_factory=list)


FIB = S.ActionType("test_msgs/action/Fibonacci", FibGoal, FibSequence, FibSequence)


@pytest.fixture
def fib_bridge(ros: Node, tmp_path: Path) -> Iterator[tuple[Any, Any]]:
    from backends import NullBackend
    from gateway.ros2.bridge import Bridge
    from gateway.server import Gateway
    from gateway.transport import ActionServer, GoalRejected

    fib = pytest.importorskip("test_msgs.action").Fibonacci

    def accept(goal: FibGoal) -> None:
        if not 0 <= goal.order <= 46:  # fib(46) is the last that fits int32
            raise GoalRejected(f"order: {goal.order} is out of range [0, 46]")

    def execute(goal: Any) -> FibSequence:
        seq = [0, 1][: goal.goal.order]
        while len(seq) < goal.goal.order:
            if goal.wait_cancel(0.05):
                return goal.canceled(FibSequence(sequence=seq))
            seq.append(seq[-1] + seq[-2])
            goal.publish_feedback(FibSequence(sequence=seq))
        return FibSequence(sequence=seq)

    port = free_port()
    gw = Gateway(NullBackend(), listen=[f"tcp/127.0.0.1:{port}"], state_dir=tmp_path)
    ActionServer(gw.node, "/test/fibonacci", FIB, execute, accept=accept)
    bridge = Bridge([f"tcp/127.0.0.1:{port}"], node_name="fib_bridge")
    bridge._action("/test/fibonacci", fib, FIB)
    thread = bridge.start()
    try:
        yield fib, bridge
    finally:
        bridge.close()
        thread.join(timeout=5)
        gw.close()


def test_actions_through_the_bridge(ros: Node, fib_bridge: tuple[Any, Any]) -> None:
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient as RosActionClient

    fib, _ = fib_bridge
    client = RosActionClient(ros, fib, "/test/fibonacci")
    try:
        assert client.wait_for_server(timeout_sec=20)
        feedback: list[Any] = []

        def send(order: int) -> Any:
            fut = client.send_goal_async(fib.Goal(order=order), feedback_callback=feedback.append)
            assert spin_until(ros, fut.done)
            return fut.result()

        h = send(8)
        assert h.accepted
        res = h.get_result_async()
        assert spin_until(ros, res.done)
        assert res.result().status == GoalStatus.STATUS_SUCCEEDED
        assert list(res.result().result.sequence) == [0, 1, 1, 2, 3, 5, 8, 13]
        # feedback is bridged (a loaded machine may lose some of the 8 on the way)
        assert spin_until(ros, lambda: len(feedback) >= 1)
        assert list(feedback[-1].feedback.sequence)[:3] == [0, 1, 1]

        assert not send(99).accepted  # refused by the gateway side, as over Zenoh

        long = send(46)  # 2.3 s at 50 ms a step
        assert long.accepted
        cancel = long.cancel_goal_async()
        assert spin_until(ros, cancel.done)
        assert len(cancel.result().goals_canceling) == 1
        res = long.get_result_async()
        assert spin_until(ros, res.done)
        assert res.result().status == GoalStatus.STATUS_CANCELED
        assert len(res.result().result.sequence) < 46

        # several goals at once
        handles = [send(n) for n in (5, 6, 7)]
        results = [h.get_result_async() for h in handles]
        assert spin_until(ros, lambda: all(r.done() for r in results))
        assert [len(r.result().result.sequence) for r in results] == [5, 6, 7]
    finally:
        client.destroy()


def test_base_and_sensors_through_ros(ros: Node, stack: Any) -> None:
    """cmd_vel from ROS moves the base; Odometry, Imu and LaserScan arrive with the
    documented frames."""
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu, LaserScan

    got: dict[str, Any] = {}

    def keep(key: str) -> Any:
        return lambda m: got.__setitem__(key, m)

    subs = [
        ros.create_subscription(Odometry, "/feedback/odom", keep("odom"), 10),
        ros.create_subscription(Imu, "/imu/chassis/refined", keep("imu"), qos_profile_sensor_data),
        ros.create_subscription(
            LaserScan, "/laser_scan/front", keep("front"), qos_profile_sensor_data
        ),
        ros.create_subscription(
            LaserScan, "/laser_scan/rear", keep("rear"), qos_profile_sensor_data
        ),
    ]
    pub = ros.create_publisher(Twist, "/control/cmd_vel", 10)
    try:
        assert spin_until(ros, lambda: len(got) == 4, timeout=30)
        assert got["odom"].header.frame_id == "odom"
        assert got["odom"].child_frame_id == "base_footprint"
        assert got["imu"].header.frame_id == "imu_chassis_link"
        assert got["front"].header.frame_id == "laser_forward_link"
        assert got["rear"].header.frame_id == "laser_back_link"
        x0 = got["odom"].pose.pose.position.x
        cmd = Twist()
        cmd.linear.x = 0.3

        def moved() -> bool:
            pub.publish(cmd)
            return got["odom"].pose.pose.position.x - x0 > 0.2

        assert spin_until(ros, moved, timeout=30)
        assert got["odom"].twist.twist.linear.x == pytest.approx(0.3, abs=0.05)
    finally:
        for s in subs:
            ros.destroy_subscription(s)
        ros.destroy_publisher(pub)


def test_robot_description_is_latched(ros: Node, stack: Any) -> None:
    """A late subscriber gets the URDF (transient local), as from robot_state_publisher."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    got: list[Any] = []
    qos = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    sub = ros.create_subscription(String, "/robot_description", got.append, qos)
    try:
        assert spin_until(ros, lambda: got)
        assert got[0].data.startswith("<?xml") and '<joint name="LEFT_J1"' in got[0].data
    finally:
        ros.destroy_subscription(sub)


def test_tf_and_tf_static_through_ros(ros: Node, stack: Any) -> None:
    """/tf follows the gateway's tf field for field; /tf_static is latched (a late
    subscriber gets the sensor frames) and sent once, not at the gateway's 1 Hz repeat."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from tf2_msgs.msg import TFMessage

    gw, _ = stack
    latched = QoSProfile(
        depth=100,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    on_ros: list[Any] = []
    on_zenoh: list[Any] = []
    zenoh_static: list[Any] = []
    with connect(gw.locator) as robot:
        subs = [
            robot.node.session.declare_subscriber(
                robot.node.key(name),
                lambda s, into=into: into.append(msgspec.msgpack.decode(s.payload.to_bytes())),
            )
            for name, into in (("/tf", on_zenoh), ("/tf_static", zenoh_static))
        ]
        sub = ros.create_subscription(
            TFMessage, "/tf", lambda m: on_ros.append(ros_builtins(m)), QoSProfile(depth=100)
        )
        static: list[Any] = []
        late = ros.create_subscription(TFMessage, "/tf_static", static.append, latched)
        try:

            def stamp(m: Any) -> tuple[int, int]:
                s = m["transforms"][0]["header"]["stamp"]
                return (s["sec"], s["nanosec"])

            def common() -> set[tuple[int, int]]:
                return {stamp(m) for m in on_ros} & {stamp(m) for m in on_zenoh}

            assert spin_until(ros, lambda: common() and static, timeout=30)
            t = min(common())
            via_ros = next(m for m in on_ros if stamp(m) == t)
            via_zenoh = next(m for m in on_zenoh if stamp(m) == t)
            assert same(via_ros, expected_ros(via_zenoh, S.TFMessage))
            children = {x["child_frame_id"] for x in via_ros["transforms"]}
            assert {"shank", "head", "left_flange", "base_footprint"} <= children

            frames = {x["child_frame_id"]: x for x in ros_builtins(static[0])["transforms"]}
            assert {"laser_forward_link", "imu_chassis_link", "left_ft"} <= frames.keys()
            # the gateway repeats its static frames every second; ROS gets them once
            n = len(zenoh_static)
            assert spin_until(ros, lambda: len(zenoh_static) >= n + 2, timeout=10)
            spin_until(ros, lambda: len(static) > 1, timeout=0.5)
            assert len(static) == 1
            last = {x["child_frame_id"]: x for x in zenoh_static[-1]["transforms"]}
            for child, x in frames.items():
                assert same(x["transform"], last[child]["transform"])
                assert x["header"]["frame_id"] == last[child]["header"]["frame_id"]
        finally:
            ros.destroy_subscription(sub)
            ros.destroy_subscription(late)
            for z in subs:
                z.undeclare()
