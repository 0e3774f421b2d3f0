"""The robot's own ROS 2 system as the gateway's backend.

:class:`Ros2Backend` is an rclpy node on the robot's graph (:mod:`.graph`). Every
endpoint of the catalog is relayed under its ROS name (plain, or the sim twins with
``ros_names="sim"`` where the upstream graph is the vendor's simulator), with the types
of the interface packages (``rgw ros2-interfaces install``):

* topics the robot publishes onto Zenoh, each subscribed on ROS only while something
  reads it (a Zenoh client, or the gateway's own taps), commands onto ROS (:mod:`.topics`);
* services (:mod:`.services`) and actions (:mod:`.actions`) forwarded;
* ``/tf`` and ``/tf_static`` as the robot publishes them, and its URDF
  (``/robot_description``) on ``_gateway/robot_description``.

The gateway in front (``gateway.server.Gateway``) does everything of its own before a
relay sees a message: size first, then the schemas' checks, ``--read-only``, the
dead-man (:meth:`Ros2Backend.hold`). The robot's supervisor is the robot's own (its
``/supervisor/*`` topic and action are forwarded): the gateway runs no supervisor of
its own in front of this backend.

Availability follows the graph: an endpoint is available while its other end (the
robot's publisher, subscriber, server or action server) is discovered; each change is an
``_gateway/events`` record naming the nodes that left or came. Stamps are the robot's as
they come (a graph with ``/clock`` runs on it: ``use_sim_time`` is the robot's affair).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any, Final, Literal

import msgspec

from gateway.provider import Backend, GoalHandle, Hub, Unavailable
from gateway.ros2.bridge import LATCHED, TF_QOS
from gateway.ros2.convert import InterfaceMissing, from_ros_converter, ros_class
from schemas import ENDPOINTS, Endpoint, MoveRobot_Goal, TFMessage
from schemas.catalog import Profile

from .actions import RobotAction
from .graph import Graph
from .navigation import BASE_GOALS, TOPIC, BaseGoals
from .services import RobotService
from .topics import LINGER_S, CommandTopic, OnDemand, RobotTopic

log = logging.getLogger("robot_gateway.ros2_backend")

MOVE_ROBOT: Final = "/control/move_robot"
STATE: Final = "/feedback/robot_server_state"
#: Seconds a motion's result waits for the robot's state to say it finished.
SETTLE_S: Final = 1.0

#: What has no counterpart on a real robot (``rgw info`` says so).
NOT_ON_ROBOT: Final = (
    "_sim/* (the simulator's own keys: ground truth, motor drop-outs, obstacles, "
    "charging contacts) and /clock (the robot's stamps are used as they come)"
)


class Ros2Backend(Backend):
    """The robot on a ROS 2 graph (``domain_id``, ``namespace``; ``ros_names`` the
    names profile the upstream graph uses)."""

    name = "ros2"
    clock: Literal["sim", "wall"] = "wall"
    extra_topics = ((TOPIC, "state"), ("/tf", "state"), ("/tf_static", "state"))

    def __init__(
        self,
        *,
        domain_id: int | None = None,
        namespace: str = "",
        ros_names: Profile = "plain",
        node_name: str = "robot_gateway_backend",
        service_timeout: float = 30.0,
    ) -> None:
        if ros_names not in ("sim", "plain"):
            raise ValueError(f"ros_names must be 'sim' or 'plain', got {ros_names!r}")
        self.ros_names: Profile = ros_names
        self.graph = Graph(domain_id=domain_id, node_name=node_name, namespace=namespace)
        self.service_timeout = service_timeout
        self.ros_domain_id = self.graph.domain_id
        self.ros_namespace = self.graph.prefix
        self.upstream = self.describe()
        self.skipped: dict[str, str] = {}
        self.provides = frozenset(e.name for e in ENDPOINTS)
        self.robot_topics: dict[str, RobotTopic] = {}
        self.commands: dict[str, CommandTopic] = {}
        self.services: dict[str, RobotService] = {}
        self.actions: dict[str, RobotAction] = {}
        self._keep: list[Any] = []
        self._static: TFMessage | None = None
        self._finished_id = 0
        self._finished_cv = threading.Condition()
        self._static_sent = 0.0
        self._urdf: str | None = None

    def ros_name(self, e: Endpoint) -> str:
        return self.graph.ros_name(e.served_name(self.ros_names))

    # --- life ---------------------------------------------------------------------------

    def start(self, hub: Hub) -> None:
        super().start(hub)
        self.base_goals = BaseGoals(hub)
        for e in ENDPOINTS:
            try:
                self._relay(hub, e)
            except InterfaceMissing as err:
                self.skipped[e.name] = str(err)
        if self.skipped:
            log.warning(
                "%d endpoints not relayed (interface packages not built here: "
                "rgw ros2-interfaces install): %s",
                len(self.skipped),
                ", ".join(sorted(self.skipped)),
            )
        hub.tap(STATE, self._on_state)
        self._relay_tf(hub)
        self._follow_description()
        self.graph.on_change = self._changed
        self.graph.every_look(self.base_goals.tick)
        self.graph.every_look(self._repeat_static)
        self.graph.start()

    def _relay(self, hub: Hub, e: Endpoint) -> None:
        ros = self.ros_name(e)
        if e.kind == "pub":
            self.robot_topics[e.name] = RobotTopic(self.graph, hub, e, ros)
        elif e.kind == "sub":
            self.commands[e.name] = CommandTopic(self.graph, e, ros)
        elif e.kind == "srv":
            self.services[e.name] = RobotService(self.graph, e, ros, self.service_timeout)
        else:
            settle = self._finished if e.name == MOVE_ROBOT else None
            self.actions[e.name] = RobotAction(self.graph, e, ros, settle)

    def _relay_tf(self, hub: Hub) -> None:
        """``/tf`` and ``/tf_static`` as the robot publishes them (robot_state_publisher's
        QoS: /tf reliable depth 100, /tf_static latched). ``/tf`` while it is wanted, as
        the robot's topics; ``/tf_static`` always (a latched message or two, repeated
        here once a second for the Zenoh clients that come later)."""
        try:
            cls = ros_class("tf2_msgs/msg/TFMessage")
        except InterfaceMissing as err:
            self.skipped["/tf"] = self.skipped["/tf_static"] = str(err)
            return
        read = from_ros_converter(cls, TFMessage)
        for topic, qos in (("/tf", TF_QOS), ("/tf_static", LATCHED)):

            def on_tf(msg: Any, topic: str = topic) -> None:
                try:
                    tf = msgspec.convert(read(msg), TFMessage)
                    if topic == "/tf_static":
                        self._static = tf
                    hub.publish(topic, tf)
                except Exception as err:
                    log.debug("%s: not relayed: %s", topic, err)

            def subscribe(topic: str = topic, on_tf: Any = on_tf, qos: Any = qos) -> Any:
                return self.graph.node.create_subscription(
                    cls, self.graph.ros_name(topic), on_tf, qos
                )

            if topic == "/tf":
                self._keep.append(OnDemand(self.graph, hub, topic, subscribe, LINGER_S))
            else:
                self._keep.append(subscribe())

    def _follow_description(self) -> None:
        """The robot's ``/robot_description`` (std_msgs/String, latched, as
        robot_state_publisher gives it), kept for ``_gateway/robot_description``: what
        ``rgw check`` reads the joints' limits from, and Foxglove the robot's shape."""
        try:
            cls = ros_class("std_msgs/msg/String")
        except InterfaceMissing as err:
            self.skipped["/robot_description"] = str(err)
            return

        def on_description(msg: Any) -> None:
            self._urdf = str(msg.data)

        self._keep.append(
            self.graph.node.create_subscription(
                cls, self.graph.ros_name("/robot_description"), on_description, LATCHED
            )
        )

    def robot_description(self) -> str | None:
        return self._urdf

    def _on_state(self, msg: Any) -> None:
        with self._finished_cv:
            self._finished_id = max(self._finished_id, int(msg.latest_finished_id))
            self._finished_cv.notify_all()

    def _finished(self, goal: msgspec.Struct, result: msgspec.Struct) -> None:
        """A motion's result comes back: wait (at most ``SETTLE_S``) until the robot's
        server state relayed here says it finished too, so that a client reading the
        state after the result sees the motion finished, as from the simulator."""
        rid = int(getattr(result, "request_id", 0))
        if rid <= 0 or not getattr(result, "success", False):
            return
        if str(getattr(goal, "type", "")).startswith("Start"):
            return  # a stream's result says it is open: it finishes later, with frames
        with self._finished_cv:
            self._finished_cv.wait_for(lambda: self._finished_id >= rid, SETTLE_S)

    def _repeat_static(self) -> None:
        """``/tf_static`` again once a second: ROS latches it, Zenoh has no latching (a
        client that comes later gets it within a second, as from the simulator)."""
        now = time.monotonic()
        if self._static is not None and now - self._static_sent >= 1.0:
            self._static_sent = now
            self.hub.publish("/tf_static", self._static)

    def _changed(self, name: str, available: bool, nodes_changed: frozenset[str]) -> None:
        e = next(e for e in ENDPOINTS if e.name == name)
        ros = self.ros_name(e)
        nodes = ", ".join(sorted(nodes_changed)) or "its node"
        if available:
            self.hub.report(
                name, "available", f"{ros} is on the robot's graph again ({nodes})", level="info"
            )
            return
        why = f"{ros} left the robot's ROS graph ({nodes} went away)"
        self.hub.report(name, "unavailable", why, level="warning")
        if name in BASE_GOALS:
            self.base_goals.lost(name, why)

    def stop(self) -> None:
        log.info(
            "forwarded to the robot: %d commands, %d calls, %d goals",
            sum(c.sent for c in self.commands.values()),
            sum(s.calls for s in self.services.values()),
            sum(a.sent for a in self.actions.values()),
        )
        self.graph.close()

    def available(self, name: str) -> bool:
        return name not in self.skipped and self.graph.available(name)

    # --- the gateway's port -------------------------------------------------------------

    def on_command(self, name: str, msg: Any) -> None:
        topic = self.commands.get(name)
        if topic is None:
            raise Unavailable(f"{name}: {self.skipped.get(name, 'not relayed')}")
        topic.send(msg)
        if name in BASE_GOALS:
            self.base_goals.sent(name, msg)

    def call(self, name: str, request: Any) -> msgspec.Struct:
        srv = self.services.get(name)
        if srv is None:
            raise Unavailable(f"{name}: {self.skipped.get(name, 'not relayed')}")
        return srv.call(request)

    def accept(self, name: str, goal: Any) -> None:
        act = self.actions.get(name)
        if act is None:
            raise Unavailable(f"{name}: {self.skipped.get(name, 'not relayed')}")
        act.accept(goal)

    def execute(self, name: str, goal: GoalHandle) -> msgspec.Struct | None:
        return self.actions[name].execute(goal)

    def hold(self, why: str) -> None:
        """The dead-man, on the robot: StopMove, a zero ``cmd_vel``, and every goal this
        gateway forwarded to the robot canceled (auto charging, motions)."""
        log.warning("holding the robot: %s", why)
        cmd_vel = self.commands.get("/control/cmd_vel")
        if cmd_vel is not None:
            cmd_vel.pub.publish(ros_class("geometry_msgs/msg/Twist")())  # all zero
        for act in self.actions.values():
            act.cancel_all()
        move = self.actions.get("/control/move_robot")
        if move is not None and move.client.server_is_ready():
            cls, fill = move._goal
            stop = MoveRobot_Goal(type="StopMove")  # the whole robot (ruling 24)
            move.client.send_goal_async(fill(cls(), stop))

    def describe(self) -> str:
        return (
            f"ROS 2 domain {self.graph.domain_id}"
            + (f", namespace {self.graph.prefix}" if self.graph.prefix else "")
            + f", {self.ros_names} names; not on a real robot: {NOT_ON_ROBOT}"
        )
