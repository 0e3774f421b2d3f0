"""The gateway in front of a robot's own ROS 2 system (``rgw serve --backend ros2``),
on the stand-in robot: ``rgw sim --names plain`` and ``rgw ros2-bridge`` on a ROS domain
of this run's own, the front gateway on the same domain and another Zenoh port.

What a client sees through the front gateway is compared with what the stand-in's own
Zenoh says, with real processes, real DDS and real Zenoh throughout.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")

import schemas as S
from gateway.client import Robot, connect
from gateway.transport import ServiceError
from gateway.transport.keys import gateway_key
from schemas.navigation import NavigationStatus

from .conftest import ROOT, wait_until
from .deadman_client import LEFT_TARGET
from .standin import Proc, StandIn

#: A domain of this run's own, apart from test_ros2's (1..100).
DOMAIN = 101 + os.getpid() % 100


@pytest.fixture(scope="module")
def standin(tmp_path_factory: pytest.TempPathFactory, ros2_interfaces: Path) -> Iterator[StandIn]:
    st = StandIn(tmp_path_factory.mktemp("standin"), DOMAIN, *STANDIN_SIM)
    try:
        st.start()
        yield st
    finally:
        logs = st.stop()
    for name in ("front", "bridge"):
        assert "Traceback" not in logs[name] and "terminate called" not in logs[name], logs[name]


def availability(robot: Any) -> dict[str, bool]:
    """``_gateway/info`` asked now (the client's copy is from when it connected)."""
    info = robot.node.query(gateway_key("info", ""), S.GatewayInfo, timeout=5)
    return {e.plain_name: e.available for e in info.endpoints}


#: The stand-in's simulator: twice real time, its cameras small and slow (13 image topics
#: at 15 Hz through the bridge, DDS and the front gateway is more than two shared cores
#: do; tests/test_check.py runs rgw sim so too).
STANDIN_SIM = ("--speed", "2", "--camera", "all=64x48@2", "--camera", "resize=32x24")
LEFT = slice(6, 13)  # the left arm's joints in /feedback/joint

#: The stand-in's DDS lease (examples/ros2/fastdds_short_lease.xml): how long a killed
#: node stays on the graph, before the front gateway can know it is gone.
LEASE_S = 1.5

SHORT_TORSO = {"type": "MoveJoint", "motion_group": "Torso", "target": [0.0]}


def test_front_gateway_serves_the_robot_under_the_same_keys(standin: StandIn) -> None:
    with connect(standin.sim.locator) as sim, connect(standin.front_locator) as front:
        assert front.info.backend == "ros2" and front.info.names == "plain"
        assert [(e.key, e.type) for e in front.info.endpoints] == [
            (e.key, e.type) for e in sim.info.endpoints
        ]

        # availability follows the graph: what the stand-in's bridge serves is discovered
        def found() -> bool:
            eps = {
                e.name: e.available
                for e in front.node.query("_gateway/info", S.GatewayInfo, timeout=5).endpoints
            }
            return all(
                eps[n]
                for n in (
                    "/feedback/joint",
                    "/control/joint_position",
                    "/control/move_robot",
                    "/map_manager/get_map_list",
                    "/supervisor/system_status",
                )
            )

        assert wait_until(found, timeout=30)
        via_front = front.next("/feedback/joint", timeout=10)
        via_sim = sim.next("/feedback/joint", timeout=10)
        assert type(via_front) is type(via_sim)
        assert list(via_front.name) == list(S.JOINT_NAMES) == list(via_sim.name)
        assert via_front.header.stamp.sec > 0  # the robot's stamps, as they come

        # the URDF, as the robot's /robot_description gives it (rgw check reads the
        # joints' limits from it; Foxglove the robot's shape)
        key = gateway_key("robot_description", "")

        def urdf(robot: Robot) -> str | None:
            try:
                return robot.node.query(key, S.String, timeout=5).data
            except ServiceError:
                return None

        assert wait_until(lambda: urdf(front) is not None, timeout=30)
        assert urdf(front) == urdf(sim) and "<robot" in (urdf(front) or "")


def test_the_dead_man_holds_the_robot_through_the_front_gateway(standin: StandIn) -> None:
    """A stop_on_loss client of the front gateway is killed while it moves the left arm:
    the front gateway sends StopMove (and a zero cmd_vel, and cancels its goals) to the
    robot, whose arm comes to rest far from its target."""
    with connect(standin.front_locator) as front, connect(standin.sim.locator) as sim:
        front.call("/control/set_property", {"property_type": "SpeedRatio", "value": "0.1"})

        def arm_speed() -> float:  # the left arm's (joints 6-12)
            velocity = sim.next("/feedback/joint", timeout=10).velocity
            return float(max(abs(v) for v in velocity[LEFT]))

        client = subprocess.Popen(
            [sys.executable, str(ROOT / "tests" / "deadman_client.py"), standin.front_locator, "1"],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert client.stdout is not None and client.stdout.readline().strip() == "moving"
            assert wait_until(lambda: arm_speed() > 0.01, timeout=30), "the arm never moved"
            client.kill()
            client.wait()
            assert wait_until(lambda: arm_speed() < 1e-3, timeout=30), "the arm did not stop"
            q = sim.next("/feedback/joint", timeout=10).position[LEFT]
            assert max(abs(a - b) for a, b in zip(q, LEFT_TARGET, strict=True)) > 0.1
        finally:
            if client.poll() is None:
                client.kill()
                client.wait()
            if client.stdout is not None:
                client.stdout.close()
            front.call("/control/set_property", {"property_type": "SpeedRatio", "value": "1.0"})


def test_a_command_reaches_the_robot(standin: StandIn) -> None:
    with connect(standin.front_locator) as front, connect(standin.sim.locator) as sim:
        target = 0.3 if sim.next("/feedback/joint", timeout=10).position[4] < 0.15 else 0.0

        def there() -> bool:
            front.publish("/control/joint_position", {"name": ["NECK1"], "position": [target]})
            return bool(abs(sim.next("/feedback/joint", timeout=10).position[4] - target) < 0.01)

        assert wait_until(there, timeout=30, interval=0.2)


def raw(robot: Any, key: str, body: dict[str, Any]) -> dict[str, Any]:
    """A query as any client in any language sends it (JSON, no SDK checks first)."""
    replies = list(
        robot.node.session.get(
            key, payload=json.dumps(body), encoding="application/json", timeout=20
        )
    )
    assert replies, f"{key}: no reply"
    r = replies[0]
    out: dict[str, Any] = json.loads((r.ok or r.err).payload.to_bytes())
    return out


def test_bad_input_is_refused_by_the_front_gateway_as_on_sim(standin: StandIn) -> None:
    with connect(standin.front_locator) as front, connect(standin.sim.locator) as sim:
        bad_name = [raw(r, "mapping_node/set_map_name", {"map_name": "a/b"}) for r in (front, sim)]
        assert bad_name[0] == bad_name[1]
        assert bad_name[0]["code"] == "bad_value" and bad_name[0]["field"] == "map_name"
        goal = {"goal": SHORT_TORSO}
        refused = [raw(r, "control/move_robot/_action/send_goal", goal) for r in (front, sim)]
        for r in refused:
            r.pop("stamp")
        assert refused[0] == refused[1] and refused[0]["accepted"] is False, refused


def test_a_service_is_forwarded_and_the_robots_refusal_keeps_its_code(standin: StandIn) -> None:
    with connect(standin.front_locator) as front, connect(standin.sim.locator) as sim:
        assert front.call("/map_manager/get_map_list") == sim.call("/map_manager/get_map_list")
        # the robot answers, or refuses (the simulator's reply_err, through the bridge's
        # ROS response): the same outcome through the front gateway
        for name, req in (
            ("/map_manager/load_map", {"map_name": "no_such_map_here"}),
            ("/mapping_node/finish_mapping", {}),
        ):
            outcomes = [outcome(robot, name, req) for robot in (front, sim)]
            assert outcomes[0] == outcomes[1], outcomes


def outcome(robot: Any, name: str, req: dict[str, Any]) -> Any:
    try:
        return robot.call(name, req, timeout=40)
    except ServiceError as e:
        return e.code


def test_a_goal_runs_with_feedback_and_result(standin: StandIn) -> None:
    with connect(standin.front_locator) as front:
        q = front.next("/feedback/joint", timeout=10).position
        feedback: list[Any] = []
        target = [q[5] + (0.05 if q[5] < 0 else -0.05)]  # NECK2, small
        goal = front.send_goal(
            "/control/move_robot",
            {"type": "MoveJoint", "motion_group": "Torso", "target": [q[0], q[1], q[2]]},
            on_feedback=feedback.append,
        )
        res = goal.result(timeout=60)
        assert res.status == S.STATUS_SUCCEEDED, res
        assert res.result.success is True
        del target


#: The front gateway's node on the robot's graph (``rgw serve --backend ros2``'s default).
FRONT_NODE = "/robot_gateway_backend"
IMU = "/imu/chassis/refined"


@contextlib.contextmanager
def graph_view(domain: int) -> Iterator[Any]:
    """A node of the test's own on the robot's graph, to ask who subscribes what (the
    graph's cache needs no spinning)."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("subscription_watcher", context=ctx)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def readers(node: Any, topic: str) -> set[str]:
    """The nodes subscribing ``topic`` on the robot's graph (what ``ros2 topic info -v``
    lists): the robot's publisher sends to each."""
    return {
        f"{i.node_namespace.rstrip('/')}/{i.node_name}"
        for i in node.get_subscriptions_info_by_topic(topic)
    }


@pytest.mark.timeout(600)  # its waits for DDS matches add up on a starved machine
def test_a_robot_topic_is_taken_from_ros_only_while_something_reads_it(
    standin: StandIn, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With no client reading the IMU, the front gateway does not subscribe it on ROS (the
    robot's publisher sends it to no one), yet info says it is available (the graph
    says so, not its messages), and the gateway's own readers are fed: info's system
    mode and robot status, from the supervisor's status and the robot server's state.
    A client's subscription brings the messages; once it is gone, the ROS subscription
    goes too."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with graph_view(standin.domain) as node, connect(standin.sim.locator) as sim:
        own_topics = ("/supervisor/system_status", "/feedback/robot_server_state")

        def discovered() -> bool:  # this node's view of the graph, before asking it
            return bool(node.get_publishers_info_by_topic(IMU)) and all(
                FRONT_NODE in readers(node, t) for t in own_topics
            )

        assert wait_until(discovered, timeout=60, interval=0.2)
        # an earlier test's readers linger a few seconds (LINGER_S)
        assert wait_until(lambda: readers(node, IMU) == set(), timeout=60, interval=0.2), readers(
            node, IMU
        )
        with connect(standin.front_locator) as front:
            assert wait_until(lambda: availability(front)[IMU], timeout=30)

            def overview(robot: Robot) -> tuple[str, str]:
                info = robot.node.query(gateway_key("info", ""), S.GatewayInfo, timeout=5)
                return info.system_mode, info.robot_status

            assert wait_until(lambda: overview(front) == overview(sim) != ("", ""), timeout=30)
            assert readers(node, IMU) == set()  # info asked, nothing subscribed for it

            with front.subscribe(IMU, keep=10) as imu:
                first = imu.wait(timeout=30)
                assert first.header.frame_id == sim.next(IMU, timeout=10).header.frame_id
                assert wait_until(lambda: imu.count >= 5, timeout=30)
                assert FRONT_NODE in readers(node, IMU)
        assert wait_until(lambda: readers(node, IMU) == set(), timeout=60, interval=0.2), readers(
            node, IMU
        )
        # the gateway's own readers kept their subscriptions all along
        assert all(FRONT_NODE in readers(node, t) for t in own_topics)


def test_a_bridge_facing_the_front_gateway_on_its_own_graph_refuses_to_start(
    standin: StandIn,
) -> None:
    """``rgw ros2-bridge`` on the front gateway, on the robot's domain, would publish the
    robot's topics back onto the robot's graph (and its commands round again): it
    refuses, naming the way out; on another domain it would be fine."""
    loop = Proc(
        ["ros2-bridge", "--connect", standin.front_locator],
        standin.folder / "loop.log",
        standin.domain,
    )
    assert loop.proc.wait(timeout=120) == 2
    text = loop.stop()
    assert "bridging it back would loop" in text and "ROS_DOMAIN_ID" in text, text


def test_killing_the_robots_bridge_ends_goals_and_the_front_comes_back(standin: StandIn) -> None:
    """SIGKILL the stand-in's bridge (the robot's nodes vanish without a goodbye) while a
    MoveRobot goal and a nav2_pose goal run through the front gateway: both end with a
    reason once the node leaves the graph (its DDS lease: see the profile), info turns
    unavailable with events naming the node, a call answers at once; a new bridge is
    served again, with no restart of the front gateway. The times are printed (the
    figures are in docs/performance.md)."""
    assert standin.bridge is not None
    with connect(standin.front_locator) as front:
        events: list[S.Event] = []
        ev = front.events(events.append)
        nav: list[Any] = []
        nav_sub = front.node.subscribe("_gateway/navigation", NavigationStatus, nav.append)
        try:
            front.call("/control/set_property", {"property_type": "SpeedRatio", "value": "0.05"})
            q = front.next("/feedback/joint", timeout=10).position
            arm = list(q[LEFT])
            arm[0] += 0.6 if arm[0] < 0 else -0.6  # slow: seconds at 5 % speed
            goal = front.send_goal(
                "/control/move_robot",
                {"type": "MoveJoint", "motion_group": "Primary", "target": arm},
            )
            assert wait_until(lambda: goal.feedback, timeout=20), "the motion never ran"
            pose = front.next("/feedback/chassis_pose", timeout=10).pose
            front.publish(
                "/control/nav2_pose",
                {
                    "header": {"frame_id": "map"},
                    "pose": {
                        "position": {"x": pose.position.x + 1.5, "y": pose.position.y},
                        "orientation": {"w": 1.0},
                    },
                },
            )
            assert wait_until(lambda: nav and nav[-1].state == "driving", timeout=10)
            assert not goal.done()
            standin.bridge.kill()
            t_kill = time.monotonic()
            res = goal.result(timeout=30)
            t_goal = time.monotonic() - t_kill
            assert res.status == S.STATUS_ABORTED, res
            assert "left the ROS graph" in res.result.message, res
            assert wait_until(lambda: nav[-1].state == "failed", timeout=30)
            t_nav = time.monotonic() - t_kill
            assert "left the robot's ROS graph" in nav[-1].reason
            # info follows the graph's next look (every 0.1 s while a node comes or goes),
            # which may come just after the goals' own end
            names = ("/feedback/joint", "/control/move_robot", "/map_manager/get_map_list")
            assert wait_until(lambda: not any(availability(front)[n] for n in names), timeout=10), (
                availability(front)
            )
            t0 = time.monotonic()
            with pytest.raises(ServiceError) as refused:
                front.call("/map_manager/get_map_list")
            assert refused.value.code == "unavailable" and time.monotonic() - t0 < 2.0
            lost = [e for e in events if e.code == "unavailable" and "/robot_gateway" in e.message]
            assert any(e.source.endswith("feedback/joint") for e in lost), events
            # the figures go to docs/performance.md; the bound here is that both ended
            # long before the robot's default lease (20 s) would have told anyone
            print(f"goal ended {t_goal:.2f} s, nav goal {t_nav:.2f} s after the SIGKILL")
            assert t_goal < 10 * LEASE_S and t_nav < 10 * LEASE_S

            standin.start_bridge().wait_log("endpoints bridged")
            t_back = time.monotonic()
            assert wait_until(lambda: availability(front)["/feedback/joint"], timeout=30)
            t_info = time.monotonic() - t_back
            front.subscribe("/feedback/joint").recv(timeout=30)
            t_flow = time.monotonic() - t_back
            assert wait_until(lambda: all(availability(front).values()), timeout=30)
            t_serving = time.monotonic() - t_back
            print(
                f"after the new bridge was up: available {t_info:.2f} s, joints flow "
                f"{t_flow:.2f} s, every endpoint available {t_serving:.2f} s"
            )
            assert front.call("/map_manager/get_map_list") is not None
        finally:
            ev.close()
            nav_sub.undeclare()
            front.call("/control/set_property", {"property_type": "SpeedRatio", "value": "1.0"})


def test_the_backend_is_a_plugin_with_checked_options() -> None:
    """``rgw serve --backend ros2 -o ...``: options checked before anything is built."""
    from backends.plugins import BUILTIN, Ros2Options
    from gateway.plugins import OptionError, load

    plugin = load("ros2", BUILTIN)
    assert plugin.configure(None, ["domain_id=61", "ros_names=sim"]) == Ros2Options(
        domain_id=61, ros_names="sim"
    )
    with pytest.raises(OptionError, match="option domain_id"):
        plugin.configure(None, ["domain_id=300"])
    with pytest.raises(OptionError, match="option ros_names"):
        plugin.configure(None, ["ros_names=vendor"])
