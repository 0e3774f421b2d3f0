"""Every endpoint the gateway serves, through the bridge, under its ROS name and type.

The robot's own interface packages are built first (the ``ros2_interfaces`` fixture:
``rgw ros2-interfaces install``). Against ``rgw sim`` and ``rgw ros2-bridge``:

* every topic the robot publishes reaches a ROS subscriber field for field as it left the
  gateway: a sample with every field set, published on the topic's Zenoh key, arrives in
  ROS equal to it; on the topics the simulator publishes, live samples arrive in ROS equal
  to those seen on Zenoh at the same time;
* every command topic reaches the gateway field for field from a ROS publisher, and the
  same bad command sent over Zenoh and over ROS is refused with the same event;
* every service answers a ROS client as it answers a Zenoh one, refusals included;
* the actions run from ROS with feedback, cancel, rejection and results;
* the ROS graph lists every served name with its type, under the sim profile here and the
  plain profile in ``test_plain_names_on_the_ros_graph``; with no robot behind the gateway
  every service's refusal (``unavailable``) reaches the ROS client.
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

import schemas as S  # noqa: E402
from gateway.client import connect  # noqa: E402
from gateway.transport import CODEC, ServiceError  # noqa: E402
from schemas import message_type  # noqa: E402
from schemas.catalog import served  # noqa: E402

from .conftest import GatewayProcess, free_port  # noqa: E402
from .ros2_helpers import (  # noqa: E402
    BridgeProcess,
    call,
    expected_ros,
    rich,
    ros_builtins,
    ros_node,
    same,
    sim_and_bridge,
    spin_until,
)

SIM = served("sim")
PUBS = [(n, e) for n, e in SIM if e.kind == "pub"]
SUBS = [(n, e) for n, e in SIM if e.kind == "sub"]
SRVS = [(n, e) for n, e in SIM if e.kind == "srv"]
#: Topics the simulator does not publish yet (the camera issue adds them): checked with
#: samples published on their keys, not live.
NOT_LIVE = frozenset(
    n for n, e in PUBS if n.startswith(("/camera", "/orbbec", "/camera_l", "/camera_r"))
)


def ros_cls(type_name: str) -> Any:
    from gateway.ros2.convert import ros_class

    return ros_class(type_name)


def qos(e: Any) -> Any:
    from gateway.ros2.bridge import qos_for

    return qos_for(e.qos)


@pytest.fixture(scope="module")
def ros(ros2_interfaces: Path) -> Iterator[Node]:
    with ros_node("robot_gateway_endpoints_test") as node:
        yield node


@pytest.fixture(scope="module")
def stack(
    tmp_path_factory: pytest.TempPathFactory, ros: Node
) -> Iterator[tuple[GatewayProcess, BridgeProcess, Any]]:
    with (
        sim_and_bridge(tmp_path_factory.mktemp("ros2_endpoints")) as (gw, br),
        connect(gw.locator, timeout=20) as robot,
    ):
        yield gw, br, robot


def test_nothing_is_left_unbridged(stack: Any) -> None:
    _, br, _ = stack
    log = br.log_path.read_text()
    assert f"{len(SIM)} endpoints bridged, 0 not" in log, log


def test_every_name_on_the_ros_graph(ros: Node, stack: Any) -> None:
    check_graph(ros, "sim")


# --- topics from the robot ------------------------------------------------------------


@pytest.mark.parametrize(("name", "e"), PUBS, ids=[n for n, _ in PUBS])
def test_topic_reaches_ros_field_for_field(ros: Node, stack: Any, name: str, e: Any) -> None:
    _, _, robot = stack
    cls, struct = ros_cls(e.type), message_type(e)
    got: list[Any] = []
    sub = ros.create_subscription(cls, name, got.append, qos(e))
    try:
        if name not in NOT_LIVE:  # live samples, seen on Zenoh and in ROS at once
            zenoh: list[Any] = []
            zsub = robot.node.subscribe(name, struct, lambda m: zenoh.append(m))
            try:

                def live_match() -> bool:
                    want = [expected_ros(msgspec.to_builtins(m), struct) for m in zenoh[-50:]]
                    return any(same(ros_builtins(r), w) for r in got[-20:] for w in want)

                assert spin_until(ros, live_match, timeout=30), (
                    f"{name}: {len(got)} ROS, {len(zenoh)} Zenoh samples, none alike"
                )
            finally:
                zsub.undeclare()
        sample = rich(struct)
        want = expected_ros(sample, struct)
        zpub = robot.node.session.declare_publisher(robot.node.key(name))
        payload = CODEC.encode(sample)
        last = [0.0]

        def arrived() -> bool:
            if time.monotonic() - last[0] > 0.2:  # until the bridge has subscribed
                zpub.put(payload)
                last[0] = time.monotonic()
            return any(same(ros_builtins(r), want) for r in got[-20:])

        try:
            assert spin_until(ros, arrived, timeout=30), f"{name}: {want} never arrived"
        finally:
            zpub.undeclare()
    finally:
        ros.destroy_subscription(sub)


# --- commands to the robot ------------------------------------------------------------


@pytest.mark.parametrize(("name", "e"), SUBS, ids=[n for n, _ in SUBS])
def test_command_reaches_the_gateway_and_is_refused_alike(
    ros: Node, stack: Any, name: str, e: Any
) -> None:
    """A command with every field set (and therefore out of every range) crosses from ROS
    to Zenoh field for field, and is refused with the same event as over Zenoh."""
    _, _, robot = stack
    cls, struct = ros_cls(e.type), message_type(e)
    sample = rich(struct)
    got_events: list[Any] = []
    events = robot.events(got_events.append)
    seen: list[Any] = []
    raw = robot.node.session.declare_subscriber(
        robot.node.key(name), lambda s: seen.append(msgspec.msgpack.decode(s.payload.to_bytes()))
    )
    zpub = robot.node.session.declare_publisher(robot.node.key(name))
    pub = ros.create_publisher(cls, name, qos(e))
    try:
        mine = [0]

        def from_zenoh() -> bool:
            if not mine[0]:
                zpub.put(CODEC.encode(sample))
                mine[0] = 1
            return any(ev.source == name for ev in got_events)

        assert spin_until(ros, from_zenoh, timeout=20), f"{name}: refused without an event"
        via_zenoh = [ev for ev in got_events if ev.source == name][-1]
        n_before = len(got_events)
        from gateway.ros2.convert import to_ros, wire_view

        msg = to_ros(msgspec.convert(sample, wire_view(struct)), cls)
        seen.clear()

        def from_ros() -> bool:
            pub.publish(msg)  # until DDS has matched the bridge's subscription
            return any(same(s, sample) for s in seen) and any(
                ev.source == name for ev in got_events[n_before:]
            )

        assert spin_until(ros, from_ros, timeout=30), f"{name}: {seen[-1:]} != {sample}"
        via_ros = [ev for ev in got_events[n_before:] if ev.source == name][-1]
        assert (via_ros.code, via_ros.field, via_ros.message) == (
            via_zenoh.code,
            via_zenoh.field,
            via_zenoh.message,
        )
    finally:
        ros.destroy_publisher(pub)
        zpub.undeclare()
        raw.undeclare()
        events.close()


# --- services ---------------------------------------------------------------------------

#: Requests that change nothing on the robot (reads, or refusals by rule), per service.
REQUESTS: dict[str, dict[str, Any]] = {
    "/control/set_property_sim": {"property_type": "SpeedRatio", "value": "7"},
    "/mapping_node/set_map_name": {"map_name": "../outside"},
    "/localization_node/relocalization": {
        "pose": {"pose": {"orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}}}
    },
    "/map_manager/load_map": {"map_name": "no_such_map_rgw_test"},
    "/map_manager/remove_map": {"map_name": "no_such_map_rgw_test"},
}
#: Services whose answer depends on the state a call leaves (start, stop, finish):
#: compared with the Zenoh answer only where that is a refusal that no call changes.
STATEFUL = frozenset(
    {
        "/mapping_node/start_mapping",
        "/mapping_node/finish_mapping",
        "/localization_node/start_localization",
        "/localization_node/stop_localization",
        "/localization_node/reset_localization",
        "/save_charging_pose",
    }
)


@pytest.mark.parametrize(("name", "e"), SRVS, ids=[n for n, _ in SRVS])
def test_service_answers_ros_as_zenoh(ros: Node, stack: Any, name: str, e: Any) -> None:
    _, _, robot = stack
    cls, srv = ros_cls(e.type), S.SERVICES[e.type]
    request = REQUESTS.get(name, {})
    try:
        # as the bridge sends it: unchecked here, so that the gateway's own checks answer
        via_zenoh: Any = robot.node.query(robot.node.key(name), srv.Response, request, 20)
        refused: ServiceError | None = None
    except ServiceError as err:
        via_zenoh, refused = None, err
    from gateway.ros2.convert import to_ros, wire_view

    req = to_ros(msgspec.convert(request, wire_view(srv.Request)), cls.Request)
    answer = ros_builtins(call(ros, cls, name, req))
    fields = set(answer)
    if refused is not None and (name not in STATEFUL or refused.code == "unavailable"):
        if {"success", "message"} <= fields:
            assert answer["success"] is False
            assert answer["message"] == f"[{refused.code}] {refused.message}"
        elif "request_id" in fields:
            assert answer["request_id"] == 0  # no id was taken
    elif via_zenoh is not None and name not in STATEFUL:
        want = expected_ros(msgspec.to_builtins(via_zenoh), srv.Response)
        if "request_id" in want:  # one counter: the ROS call came after the Zenoh one
            assert answer.pop("request_id") > want.pop("request_id")
        assert same(answer, want), f"{name}: ROS {answer} != Zenoh {want}"
    else:  # a state-changing call: a well-formed answer, a refusal with its code
        if answer.get("success") is False:
            assert answer["message"].startswith("["), answer


# --- actions ------------------------------------------------------------------------------


def send(ros: Node, client: Any, goal: Any, feedback: list[Any]) -> Any:
    fut = client.send_goal_async(goal, feedback_callback=feedback.append)
    assert spin_until(ros, fut.done), "no answer to the goal"
    return fut.result()


def result_of(ros: Node, handle: Any, timeout: float = 60) -> Any:
    res = handle.get_result_async()
    assert spin_until(ros, res.done, timeout), "no result"
    return res.result()


def test_move_robot_from_ros(ros: Node, stack: Any) -> None:
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from robot_interfaces.action import MoveRobot

    _, _, robot = stack
    name = "/control/move_robot_sim"
    client = ActionClient(ros, MoveRobot, name)
    try:
        assert client.wait_for_server(timeout_sec=20)
        feedback: list[Any] = []
        goal = MoveRobot.Goal(type="MoveJoint", motion_group="Torso", target=[0.1, 0.0, 0.0])
        h = send(ros, client, goal, feedback)
        assert h.accepted
        r = result_of(ros, h)
        assert r.status == GoalStatus.STATUS_SUCCEEDED, r.result
        assert r.result.success and r.result.request_id > 0
        # the document's MoveRobot has no feedback fields, nor a result message (ruling
        # 10): progress and the reason are Zenoh's; ROS sees that the goal is alive
        assert spin_until(ros, lambda: feedback), "no feedback"
        assert list(type(feedback[-1].feedback).get_fields_and_field_types()) == []
        assert list(type(r.result).get_fields_and_field_types()) == ["success", "request_id"]
        state = robot.next("/feedback/robot_server_state", timeout=10)
        assert state.latest_finished_id >= r.result.request_id

        # the same bad goal: refused over Zenoh with a reason, rejected in ROS
        bad = {"type": "MoveJoint", "motion_group": "Torso", "target": [9.0, 0.0, 0.0]}
        with pytest.raises(Exception, match="target"):
            robot.send_goal(name, bad)
        assert not send(ros, client, MoveRobot.Goal(**bad), []).accepted

        moving: list[Any] = []
        long = send(
            ros,
            client,
            MoveRobot.Goal(
                type="MoveJoint", motion_group="Primary", target=[0.5, 0, 0, -1.2, 0, 0, 0]
            ),
            moving,
        )
        assert long.accepted
        assert spin_until(ros, lambda: moving), "no feedback: the motion did not start"
        cancel = long.cancel_goal_async()
        assert spin_until(ros, cancel.done)
        assert len(cancel.result().goals_canceling) == 1
        r = result_of(ros, long)
        assert r.status == GoalStatus.STATUS_CANCELED
        assert not r.result.success
    finally:
        client.destroy()


def test_change_system_mode_from_ros(ros: Node, stack: Any) -> None:
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from supervisor_interfaces.action import ChangeSystemMode
    from supervisor_interfaces.msg import SystemMode

    _, _, robot = stack
    name = "/supervisor/change_system_mode"
    client = ActionClient(ros, ChangeSystemMode, name)
    try:
        assert client.wait_for_server(timeout_sec=20)
        before = robot.next("/supervisor/system_status", timeout=10).current_mode.mode
        target = 2 if before != 2 else 4
        feedback: list[Any] = []
        h = send(ros, client, ChangeSystemMode.Goal(target_mode=SystemMode(mode=target)), feedback)
        assert h.accepted
        r = result_of(ros, h)
        assert r.status == GoalStatus.STATUS_SUCCEEDED, r.result.message
        assert r.result.success and r.result.message
        # feedback and result travel on different topics: the last to arrive may be any
        assert spin_until(ros, lambda: any(f.feedback.progress == 100.0 for f in feedback))
        now = robot.next(
            "/supervisor/system_status", timeout=10, where=lambda m: m.current_mode.mode == target
        )
        assert now.current_mode.mode == target
        bad = ChangeSystemMode.Goal(target_mode=SystemMode(mode=7))
        with pytest.raises(Exception, match="mode"):
            robot.send_goal(name, {"target_mode": {"mode": 7}})
        assert not send(ros, client, bad, []).accepted
        if 1 <= before <= 4:  # back where it was (STANDBY is no goal)
            back = send(ros, client, ChangeSystemMode.Goal(target_mode=SystemMode(mode=before)), [])
            assert back.accepted and result_of(ros, back).result.success
    finally:
        client.destroy()


@pytest.mark.parametrize("name", ["/auto_charing", "/auto_charging"])
def test_auto_charging_from_ros_as_from_zenoh(ros: Node, stack: Any, name: str) -> None:
    from action_msgs.msg import GoalStatus
    from nav_interfaces.action import AutoCharging
    from rclpy.action import ActionClient

    _, _, robot = stack
    try:
        zgoal = robot.send_goal(name, {"force": True})
        zres = zgoal.result(60)
        z_accepted = True
    except Exception:
        z_accepted, zres = False, None
    client = ActionClient(ros, AutoCharging, name)
    try:
        assert client.wait_for_server(timeout_sec=20)
        h = send(ros, client, AutoCharging.Goal(force=True), [])
        assert h.accepted == z_accepted
        if h.accepted:
            r = result_of(ros, h)
            assert r.result.result == zres.result.result  # type: ignore[union-attr]
            assert (r.status == GoalStatus.STATUS_SUCCEEDED) == (zres.status == S.STATUS_SUCCEEDED)  # type: ignore[union-attr]
    finally:
        client.destroy()


# --- the graph, both name profiles; refusals with no robot behind -----------------------


def check_graph(node: Node, profile: Any, prefix: str = "") -> None:
    from rclpy.action import get_action_names_and_types

    want = {prefix + n: e for n, e in served(profile)}

    def graph() -> dict[str, set[str]]:
        out: dict[str, set[str]] = {}
        for n, ts in node.get_topic_names_and_types():
            out.setdefault(n, set()).update(ts)
        for n, ts in node.get_service_names_and_types():
            out.setdefault(n, set()).update(ts)
        for n, ts in get_action_names_and_types(node):
            out.setdefault(n, set()).update(ts)
        return out

    def complete() -> bool:
        g = graph()
        return all(e.type in g.get(n, set()) for n, e in want.items())

    assert spin_until(node, complete, timeout=30), sorted(
        f"{n}: {e.type}" for n, e in want.items() if e.type not in graph().get(n, set())
    )


#: Requests that pass every rule, so that only the missing robot refuses them.
VALID: dict[str, dict[str, Any]] = {
    "/control/set_property": {"property_type": "SpeedRatio", "value": "0.5"},
    "/mapping_node/set_map_name": {"map_name": "hall"},
    "/localization_node/relocalization": {"pose": {"pose": {"orientation": {"w": 1.0}}}},
    "/map_manager/load_map": {"map_name": "hall"},
    "/map_manager/remove_map": {"map_name": "hall"},
}


def test_plain_names_on_the_ros_graph_and_refusals_reach_ros(ros: Node, tmp_path: Path) -> None:
    """A gateway with no robot (plain names): the bridge serves every plain name, and
    every service's refusal (unavailable) reaches the ROS client."""
    from backends import NullBackend
    from gateway.ros2.bridge import Bridge
    from gateway.ros2.convert import to_ros, wire_view
    from gateway.server import Gateway

    port, ns = free_port(), "plain_robot"  # a namespace of its own: no name meets the sim's
    gw = Gateway(
        NullBackend(),
        listen=[f"tcp/127.0.0.1:{port}"],
        state_dir=tmp_path,
        names="plain",
        namespace=ns,
    )
    bridge = Bridge([f"tcp/127.0.0.1:{port}"], namespace=ns, node_name="plain_bridge")
    thread = bridge.start()
    try:
        assert not bridge.skipped
        check_graph(ros, "plain", f"/{ns}")
        for n, e in served("plain"):
            if e.kind != "srv":
                continue
            cls, srv = ros_cls(e.type), S.SERVICES[e.type]
            request = to_ros(msgspec.convert(VALID.get(n, {}), wire_view(srv.Request)), cls.Request)
            answer = ros_builtins(call(ros, cls, f"/{ns}{n}", request))
            if "message" in answer:
                assert answer["success"] is False
                assert answer["message"].startswith("[unavailable]"), (n, answer)
            elif "request_id" in answer:
                assert answer["request_id"] == 0
    finally:
        bridge.close()
        thread.join(timeout=5)
        gw.close()


def test_zenoh_subscription_only_while_ros_subscribes(ros: Node, tmp_path: Path) -> None:
    """A camera nobody watches in ROS is not subscribed on Zenoh, so it is not rendered
    for the bridge; its ROS publisher exists from the start all the same."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    from backends import NullBackend
    from gateway.ros2.bridge import Bridge
    from gateway.server import Gateway

    port, ns = free_port(), "lazy_robot"
    gw = Gateway(NullBackend(), listen=[f"tcp/127.0.0.1:{port}"], state_dir=tmp_path, namespace=ns)
    watch = gw.node.session.declare_publisher(gw.node.key("/camera/left_eye"))
    bridge = Bridge([f"tcp/127.0.0.1:{port}"], namespace=ns, node_name="lazy_bridge")
    thread = bridge.start()
    topic = f"/{ns}/camera/left_eye"
    try:
        assert spin_until(ros, lambda: ros.count_publishers(topic) == 1)
        time.sleep(0.5)  # several of the bridge's looks at its subscribers
        assert not watch.matching_status.matching, "subscribed on Zenoh for nobody"
        sub = ros.create_subscription(Image, topic, lambda _m: None, qos_profile_sensor_data)
        assert spin_until(ros, lambda: watch.matching_status.matching, timeout=10)
        ros.destroy_subscription(sub)
        assert spin_until(ros, lambda: not watch.matching_status.matching, timeout=10)
    finally:
        watch.undeclare()
        bridge.close()
        thread.join(timeout=5)
        gw.close()
