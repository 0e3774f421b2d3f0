"""The rclpy bridge: every endpoint the gateway serves, under its ROS 2 name and type.

It is a Zenoh client of the gateway and a ROS 2 node at once. Topics cross in both
directions (a ROS command reaches the gateway unchecked, so the gateway checks it and
refuses it exactly as it would a Zenoh one, on ``_gateway/events``); a ROS service call
becomes a Zenoh query (a ``reply_err`` becomes ``success = false`` with the code and
the reason in ``message``, where the response has those fields); an action goal becomes
a Zenoh goal, with its feedback, cancel and result. ``/clock`` comes from the simulator.

Endpoints whose interface package is not built here are listed at start-up with the
reason and skipped; the rest are served.

QoS: images, lidars, IMU and camera info are sensor data (best effort, depth 5); state,
commands and the clock are reliable (depth 10).

>>> with Bridge(["tcp/127.0.0.1:7447"]) as bridge:       # doctest: +SKIP
...     bridge.spin()
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from typing import Any

import msgspec
import rclpy
from rclpy.action.server import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node as RosNode
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from gateway.client import Robot, connect
from gateway.transport import CODEC, ActionClient, GoalRejected, ServiceError, format_of
from gateway.transport.node import _bytes
from schemas import (
    ACTIONS,
    BY_NAME,
    SERVICES,
    STATUS_CANCELED,
    STATUS_SUCCEEDED,
    ActionType,
    Clock,
)
from schemas import message_type as struct_of_topic

from .convert import InterfaceMissing, fill_ros, from_ros, ros_class, to_ros

log = logging.getLogger("robot_gateway.ros2")

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def qos_for(kind: str) -> QoSProfile:
    return qos_profile_sensor_data if kind in ("image", "sensor") else RELIABLE


class Bridge:
    """Serve the gateway at ``connect`` (namespace ``namespace``) on ROS 2."""

    def __init__(
        self,
        connect_to: Sequence[str] = ("tcp/127.0.0.1:7447",),
        namespace: str = "",
        timeout: float = 30.0,
        node_name: str = "robot_gateway",
        args: list[str] | None = None,
    ) -> None:
        self.robot: Robot = connect(list(connect_to), namespace=namespace, timeout=timeout)
        if not rclpy.ok():
            rclpy.init(args=args)
        self._ros_ns = f"/{namespace}" if namespace else ""
        self.node = RosNode(node_name)
        self.group = ReentrantCallbackGroup()
        self.served: dict[str, str] = {}
        self.skipped: dict[str, str] = {}
        self._keep: list[Any] = []
        self._stop = threading.Event()
        for ep in self.robot.info.endpoints:
            try:
                self._bridge(ep.name, ep.kind, ep.type)
                self.served[ep.name] = ep.type
            except InterfaceMissing as e:
                self.skipped[ep.name] = str(e)
        self._bridge_clock()
        if self.skipped:
            pkgs = sorted({why.split("'")[1] for why in self.skipped.values() if "'" in why})
            log.warning(
                "%d endpoints not bridged: interface packages not built here: %s "
                "(see README, 'ROS 2')",
                len(self.skipped),
                ", ".join(pkgs),
            )
        log.info("bridging %d endpoints of %s", len(self.served), self.robot.info.backend)
        self.executor = MultiThreadedExecutor(num_threads=8)
        self.executor.add_node(self.node)

    def ros_name(self, name: str) -> str:
        return self._ros_ns + name

    # --- wiring -------------------------------------------------------------------------

    def _bridge(self, name: str, kind: str, type_name: str) -> None:
        e = BY_NAME[name]
        if kind == "pub":
            self._topic_out(name, ros_class(type_name), struct_of_topic(e), qos_for(e.qos))
        elif kind == "sub":
            self._topic_in(name, ros_class(type_name), struct_of_topic(e), qos_for(e.qos))
        elif kind == "srv":
            self._service(name, ros_class(type_name), type_name)
        else:
            self._action(name, ros_class(type_name), ACTIONS[type_name])

    def _topic_out(
        self, name: str, cls: Any, struct: type[msgspec.Struct], qos: QoSProfile
    ) -> None:
        pub = self.node.create_publisher(cls, self.ros_name(name), qos)

        failed: list[int] = []

        def on_sample(sample: Any) -> None:
            body = _bytes(sample.payload)
            try:
                msg = CODEC.decode(body, struct, format_of(str(sample.encoding), body))
                pub.publish(to_ros(msg, cls))
            except Exception:
                if not failed:  # once, not at the topic's rate
                    log.exception("%s: could not bridge a sample to ROS", name)
                failed.append(1)

        self._keep.append(
            self.robot.node.session.declare_subscriber(self.robot.node.key(name), on_sample)
        )

    def _topic_in(self, name: str, cls: Any, struct: type[msgspec.Struct], qos: QoSProfile) -> None:
        zpub = self.robot.node.publisher(name, "command")

        def on_ros(msg: Any) -> None:
            zpub.put_bytes(CODEC.encode(from_ros(msg, struct)))

        self._keep.append(
            self.node.create_subscription(
                cls, self.ros_name(name), on_ros, qos, callback_group=self.group
            )
        )

    def _service(self, name: str, cls: Any, type_name: str) -> None:
        srv = SERVICES[type_name]
        key = self.robot.node.key(name)

        def on_call(request: Any, response: Any) -> Any:
            req = from_ros(request, srv.Request)
            try:
                fill_ros(response, self.robot.node.query(key, srv.Response, req, timeout=30))
            except (ServiceError, TimeoutError) as e:
                code = getattr(e, "code", "timeout")
                text = getattr(e, "message", str(e))
                if hasattr(response, "success"):
                    response.success = False
                if hasattr(response, "message"):
                    response.message = f"[{code}] {text}"
                log.warning("%s: %s", name, text)
            return response

        self._keep.append(
            self.node.create_service(cls, self.ros_name(name), on_call, callback_group=self.group)
        )

    def _action(self, name: str, cls: Any, act: ActionType) -> None:
        client = ActionClient(self.robot.node, name, act)
        pending: dict[int, Any] = {}  # id(ROS goal request) -> the Zenoh goal, until it runs
        running: dict[bytes, Any] = {}  # ROS goal id -> the Zenoh goal, while it runs
        lock = threading.Lock()

        def on_goal(goal_request: Any) -> GoalResponse:
            try:  # the goal goes as builtins: the gateway checks it, as a Zenoh one
                zgoal = client.send_goal(from_ros(goal_request, act.Goal))  # type: ignore[arg-type]
            except (GoalRejected, TimeoutError, ServiceError) as e:
                log.info("%s: goal rejected: %s", name, e)
                return GoalResponse.REJECT
            with lock:
                pending[id(goal_request)] = zgoal
            return GoalResponse.ACCEPT

        def on_cancel(goal_handle: Any) -> CancelResponse:
            with lock:
                zgoal = running.get(bytes(goal_handle.goal_id.uuid)) or pending.get(
                    id(goal_handle.request)
                )
            if zgoal is None:
                return CancelResponse.REJECT
            r = zgoal.cancel()
            return CancelResponse.ACCEPT if r.goals_canceling else CancelResponse.REJECT

        def execute(goal_handle: Any) -> Any:
            uuid = bytes(goal_handle.goal_id.uuid)
            with lock:
                zgoal = pending.pop(id(goal_handle.request), None)
                if zgoal is not None:
                    running[uuid] = zgoal
            try:
                return run(goal_handle, zgoal)
            finally:
                with lock:
                    running.pop(uuid, None)

        def run(goal_handle: Any, zgoal: Any) -> Any:
            result_cls = cls.Result
            if zgoal is None:
                goal_handle.abort()
                return result_cls()
            early = list(zgoal.feedback)  # what came before this callback ran
            zgoal.on_feedback = lambda fb: goal_handle.publish_feedback(to_ros(fb, cls.Feedback))
            for fb in early:
                goal_handle.publish_feedback(to_ros(fb, cls.Feedback))
            res = zgoal.result()
            out = to_ros(res.result, result_cls)
            if res.status == STATUS_SUCCEEDED:
                goal_handle.succeed()
            elif res.status == STATUS_CANCELED:
                # the Zenoh side may finish the cancel before rclpy has moved the goal to
                # CANCELING (canceled() is refused before that): give it a moment
                deadline = time.monotonic() + 2.0
                while not goal_handle.is_cancel_requested and time.monotonic() < deadline:
                    time.sleep(0.001)
                if goal_handle.is_cancel_requested:
                    goal_handle.canceled()
                else:  # canceled on the Zenoh side by someone else
                    goal_handle.abort()
            else:
                goal_handle.abort()
            return out

        self._keep.append(
            ActionServer(
                self.node,
                cls,
                self.ros_name(name),
                execute,
                goal_callback=on_goal,
                cancel_callback=on_cancel,
                callback_group=self.group,
            )
        )

    def _bridge_clock(self) -> None:
        if self.robot.info.clock != "sim":
            return
        try:
            cls = ros_class("rosgraph_msgs/msg/Clock")
        except InterfaceMissing as e:
            self.skipped["/clock"] = str(e)
            return
        self._topic_out("/clock", cls, Clock, RELIABLE)

    # --- life ---------------------------------------------------------------------------

    def spin(self) -> None:
        """Run until :meth:`close` (from another thread or a signal handler)."""
        while not self._stop.is_set() and rclpy.ok():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except ExternalShutdownException:  # rclpy was shut down under us: done
                return

    def start(self) -> threading.Thread:
        t = threading.Thread(target=self.spin, name="ros2-bridge", daemon=True)
        t.start()
        return t

    def close(self) -> None:
        self._stop.set()
        for k in self._keep:
            try:
                if hasattr(k, "undeclare"):
                    k.undeclare()
            except Exception:
                pass
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.robot.close()

    def __enter__(self) -> Bridge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
