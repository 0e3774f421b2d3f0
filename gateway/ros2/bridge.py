"""The rclpy bridge: every endpoint the gateway serves, under its ROS 2 name and type.

It is a Zenoh client of the gateway and a ROS 2 node at once. Topics cross in both
directions (a ROS command reaches the gateway unchecked, so the gateway checks it and
refuses it exactly as it would a Zenoh one, on ``_gateway/events``); a ROS service call
becomes a Zenoh query (a ``reply_err`` becomes ``success = false`` with the code and
the reason in ``message``, where the response has those fields); an action goal becomes
a Zenoh goal, with its feedback, cancel and result. ``/clock`` comes from the simulator;
``/robot_description``, ``/tf`` and ``/tf_static`` from the gateway's frame tree.

Endpoints whose interface package is not built here (``rgw ros2-interfaces install``)
are listed at start-up with the reason and skipped; the rest are served.

Every ROS publisher is declared at start-up, so that ``ros2 topic list`` shows the whole
robot; the Zenoh subscription behind it exists only while a ROS subscriber does (the
publishers' subscription counts are polled every ``WATCH_PERIOD``), so a camera nobody
watches in ROS is not rendered for the bridge (:mod:`.topics`).

A refused service call (the gateway's ``reply_err``) becomes ``success = false`` with
``[code] reason`` in ``message`` where the ROS response has those fields (Trigger, the
map services); the document's types without them (SetProperty, Empty) keep their
defaults (SetProperty's ``request_id`` 0: no id was taken), and the bridge logs the
reason.

QoS: images, lidars, IMU and camera info are sensor data (best effort, depth 5); state,
commands and the clock are reliable (depth 10); ``/tf`` is reliable with depth 100 and
``/robot_description`` and ``/tf_static`` are latched (transient local, depth 1), as
tf2_ros's broadcasters and robot_state_publisher make them.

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
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from gateway.client import Robot, connect
from gateway.transport import CODEC, ActionClient, GoalRejected, ServiceError
from gateway.transport.keys import gateway_key
from schemas import (
    ACTIONS,
    BY_NAME,
    SERVICES,
    STATUS_CANCELED,
    STATUS_SUCCEEDED,
    ActionType,
    Clock,
    String,
    TFMessage,
)
from schemas import message_type as struct_of_topic

from .convert import (
    InterfaceMissing,
    fill_ros,
    from_ros,
    from_ros_converter,
    ros_class,
    to_ros,
    wire_view,
)
from .topics import LatchedTopic, LazyTopic

log = logging.getLogger("robot_gateway.ros2")

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: What tf2_ros's broadcasters use: /tf reliable with depth 100, /tf_static latched.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
#: Seconds between looks at the ROS subscription counts of the bridged topics.
WATCH_PERIOD = 0.1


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
        self._owns_rclpy = not rclpy.ok()
        if self._owns_rclpy:
            rclpy.init(args=args)
        self._ros_ns = f"/{namespace}" if namespace else ""
        self.node = RosNode(node_name)
        self.group = ReentrantCallbackGroup()
        self.served: dict[str, str] = {}
        self.skipped: dict[str, str] = {}
        self._keep: list[Any] = []
        self._lazy: list[LazyTopic] = []
        self._latched: list[LatchedTopic] = []
        self._stop = threading.Event()
        for ep in self.robot.info.endpoints:
            try:
                self._bridge(ep.name, ep.kind, ep.type)
                self.served[ep.name] = ep.type
            except InterfaceMissing as e:
                self.skipped[ep.name] = str(e)
        self._bridge_clock()
        self._bridge_frame_tree()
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
        self._watcher = threading.Thread(target=self._watch, name="ros2-bridge-watch", daemon=True)
        self._watcher.start()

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
        view = wire_view(struct)  # decoded without copies or second checks
        self._lazy.append(LazyTopic(self, name, pub, cls, view))

    def _topic_in(self, name: str, cls: Any, struct: type[msgspec.Struct], qos: QoSProfile) -> None:
        zpub = self.robot.node.publisher(name, "command")

        convert = from_ros_converter(cls, struct)
        encode = CODEC.encode

        def on_ros(msg: Any) -> None:
            zpub.put_bytes(encode(convert(msg)))

        self._keep.append(
            self.node.create_subscription(
                cls, self.ros_name(name), on_ros, qos, callback_group=self.group
            )
        )

    def _service(self, name: str, cls: Any, type_name: str) -> None:
        srv = SERVICES[type_name]
        key = self.robot.node.key(name)

        read = from_ros_converter(cls.Request, srv.Request)

        def on_call(request: Any, response: Any) -> Any:
            req = read(request)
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

    def _bridge_frame_tree(self) -> None:
        """The robot model and its frame tree, as robot_state_publisher gives them:

        * ``/robot_description`` (std_msgs/String, latched) from the gateway's
          ``_gateway/robot_description``;
        * ``/tf`` (tf2_msgs/TFMessage, reliable, depth 100) from the gateway's ``tf``;
        * ``/tf_static`` (latched: transient local, depth 1) from ``tf_static``, published
          again only when a frame changes.

        A backend without a robot model has none of them; without tf2_msgs (``rgw
        ros2-interfaces install`` builds it) ``/tf`` and ``/tf_static`` are named as not
        bridged."""
        try:
            cls = ros_class("std_msgs/msg/String")
            body = self.robot.node.query(
                gateway_key("robot_description", self.robot.node.namespace), String, timeout=5.0
            )
        except Exception as e:  # no robot model on this backend, or no std_msgs
            log.info("/robot_description, /tf, /tf_static: not published (%s)", e)
            return
        pub = self.node.create_publisher(cls, self.ros_name("/robot_description"), LATCHED)
        pub.publish(cls(data=body.data))
        self._keep.append(pub)
        log.info("/robot_description: the URDF, latched (%d bytes)", len(body.data))
        try:
            tf_cls = ros_class("tf2_msgs/msg/TFMessage")
        except InterfaceMissing as e:
            self.skipped["/tf"] = self.skipped["/tf_static"] = str(e)
            return
        self._topic_out("/tf", tf_cls, TFMessage, TF_QOS)
        self._latched.append(
            LatchedTopic(self, "/tf_static", tf_cls, TFMessage, LATCHED, _static_frames)
        )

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

    def _watch(self) -> None:
        """Follow the ROS subscribers: a Zenoh subscription only while one exists."""
        while not self._stop.wait(WATCH_PERIOD):
            for topic in self._lazy:
                try:
                    topic.update()
                except Exception:  # a shutting-down rclpy or Zenoh: the next look retries
                    log.debug("%s: subscription update failed", topic.name, exc_info=True)

    def close(self) -> None:
        """Stop serving; every thread the bridge started ends before this returns."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._watcher.join(timeout=2)
        for topic in self._lazy:
            topic.stop()
        for latched in self._latched:
            latched.stop()
        for k in self._keep:
            try:
                if hasattr(k, "undeclare"):
                    k.undeclare()
                elif hasattr(k, "destroy"):
                    k.destroy()
            except Exception:
                pass
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.robot.close()
        if self._owns_rclpy and rclpy.ok():
            rclpy.shutdown()

    def __enter__(self) -> Bridge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _static_frames(msg: Any) -> tuple[Any, ...]:
    """What a static frame tree says, stamps aside."""
    out = []
    for t in msg.transforms:
        tr, r = t.transform.translation, t.transform.rotation
        out.append((t.header.frame_id, t.child_frame_id, tr.x, tr.y, tr.z, r.x, r.y, r.z, r.w))
    return tuple(out)
