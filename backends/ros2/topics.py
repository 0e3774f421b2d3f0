"""The robot's topics, both ways: what it publishes onto Zenoh, what clients command onto ROS.

* :class:`RobotTopic`: a topic the robot publishes. A ROS subscription, with the QoS the
  robot's publishers use (the bridge's table, :func:`gateway.ros2.bridge.qos_for`),
  turns each message into the catalog's Struct (checked, as the simulator's) and
  publishes it through the gateway's hub. Images are subscribed only while a Zenoh
  subscriber watches them (``hub.watched``), so the robot renders and sends a camera for
  the gateway only while someone looks, as the simulator does.
* :class:`CommandTopic`: a topic the robot subscribes. The gateway has decoded and
  checked the command (size first) before :meth:`CommandTopic.send` sees it; a command
  with no subscriber on the robot's graph is refused as unavailable, not dropped.

Both are available while their other end is discovered on the graph.
"""

from __future__ import annotations

import copy
import logging
import threading
from typing import Any

import msgspec
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

from gateway.provider import Hub, Unavailable
from gateway.ros2.bridge import qos_for
from gateway.ros2.convert import from_ros_converter, ros_class, ros_filler
from schemas import Endpoint, message_type

from .graph import Graph

log = logging.getLogger("robot_gateway.ros2_backend")

#: Messages a robot topic's subscription keeps while this process is busy.
QUEUE = 100


class RobotTopic:
    """One topic the robot publishes, relayed to the gateway as it comes."""

    def __init__(self, graph: Graph, hub: Hub, e: Endpoint, ros_name: str) -> None:
        self.graph, self.hub, self.name, self.ros_name = graph, hub, e.name, ros_name
        self.cls = ros_class(e.type)
        # the robot's reliability and durability, a deeper queue here: a stall of this
        # process is then a delay, not a drop (the history depth is the reader's own)
        self.qos = copy.copy(qos_for(e.qos))
        self.qos.depth = max(self.qos.depth, QUEUE)
        self._group = MutuallyExclusiveCallbackGroup()  # in order, beside the other topics
        self.lazy = e.qos == "image"
        self.received = 0
        self.failed = 0
        struct = message_type(e)
        read = from_ros_converter(self.cls, struct)
        convert, publish, name = msgspec.convert, hub.publish, e.name

        def on_message(msg: Any) -> None:
            try:
                publish(name, convert(read(msg), struct))
                self.received += 1
            except Exception as err:
                if not self.failed:  # once, not at the topic's rate
                    log.warning("%s: a message from the robot was not relayed: %s", name, err)
                    hub.report(
                        name, "bad_value", f"a message from the robot: {err}", level="warning"
                    )
                self.failed += 1

        self._on_message = on_message
        self._sub: Any = None
        self._lock = threading.Lock()
        if not self.lazy:
            self._subscribe()
        graph.probe(e.name, lambda: graph.publishers(ros_name))
        if self.lazy:
            graph.every_look(self.update)

    def _subscribe(self) -> None:
        self._sub = self.graph.node.create_subscription(
            self.cls, self.ros_name, self._on_message, self.qos, callback_group=self._group
        )

    def update(self) -> None:
        """Subscribed on ROS while a Zenoh subscriber watches (images only)."""
        wanted = self.hub.watched(self.name)
        with self._lock:
            if wanted and self._sub is None:
                self._subscribe()
            elif not wanted and self._sub is not None:
                self.graph.node.destroy_subscription(self._sub)
                self._sub = None


class CommandTopic:
    """One topic the robot subscribes: checked commands, published on ROS."""

    def __init__(self, graph: Graph, e: Endpoint, ros_name: str) -> None:
        self.name, self.ros_name = e.name, ros_name
        cls = ros_class(e.type)
        self._fill = ros_filler(cls, message_type(e))
        self._cls = cls
        self.pub = graph.node.create_publisher(cls, ros_name, qos_for(e.qos))
        self.sent = 0
        self._lock = threading.Lock()
        graph.probe(e.name, lambda: graph.subscribers(ros_name))
        self._graph = graph

    def send(self, msg: msgspec.Struct) -> None:
        if not self._graph.available(self.name):
            raise Unavailable(f"{self.name}: no subscriber of {self.ros_name} on the robot's graph")
        with self._lock:
            self.pub.publish(self._fill(self._cls(), msg))
            self.sent += 1
