"""The robot's topics, both ways: what it publishes onto Zenoh, what clients command onto ROS.

* :class:`RobotTopic`: a topic the robot publishes. A ROS subscription, with the QoS the
  robot's publishers use (the bridge's table, :func:`gateway.ros2.bridge.qos_for`),
  turns each message into the catalog's Struct (checked, as the simulator's) and
  publishes it through the gateway's hub. It exists only while the topic is wanted
  (:class:`OnDemand`).
* :class:`OnDemand`: a ROS subscription that exists while something reads its topic
  (``hub.wanted``: a Zenoh subscriber, or a reader in the gateway's process: the
  overview's and the backend's taps of the robot's state), and ``LINGER_S`` after. The
  robot sends nothing the gateway would throw away: every message a process on the
  hop handles delays the others (the joints' added latency and losses under load were
  mostly the other topics' traffic, docs/performance.md), and a camera is rendered for
  the gateway only while someone looks, as on the simulator. A client's first message
  of a topic nobody read waits for the new subscription's DDS match (and the robot's
  side to start sending: the stand-in's bridge subscribes its Zenoh then).
* :class:`CommandTopic`: a topic the robot subscribes. The gateway has decoded and
  checked the command (size first) before :meth:`CommandTopic.send` sees it; a command
  with no subscriber on the robot's graph is refused as unavailable, not dropped.

Both are available while their other end is discovered on the graph.
"""

from __future__ import annotations

import copy
import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Final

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
#: Seconds a subscription outlives the last reader of its topic: a client that reads a
#: topic in turns (``robot.next`` in a loop, ``rgw check``'s checks one after the other)
#: does not wait for a new DDS match each time.
LINGER_S: Final = 3.0


class OnDemand:
    """The ROS subscription ``subscribe()`` makes, while ``hub.wanted(name)`` (checked at
    each :meth:`update`, the graph's looks) and ``linger`` s after."""

    def __init__(
        self, graph: Graph, hub: Hub, name: str, subscribe: Callable[[], Any], linger: float
    ) -> None:
        if linger < 0:
            raise ValueError(f"linger must be >= 0 s, got {linger}")
        self.graph, self.hub, self.name, self.linger = graph, hub, name, linger
        self._subscribe = subscribe
        self._sub: Any = None
        self._wanted_at = -float("inf")
        self._lock = threading.Lock()
        graph.every_look(self.update)

    @property
    def subscribed(self) -> bool:
        return self._sub is not None

    def update(self) -> None:
        now = time.monotonic()
        if self.hub.wanted(self.name):
            self._wanted_at = now
        keep = now - self._wanted_at <= self.linger
        with self._lock:
            if keep and self._sub is None:
                self._sub = self._subscribe()
                log.debug("%s: subscribed on ROS (wanted)", self.name)
            elif not keep and self._sub is not None:
                self.graph.node.destroy_subscription(self._sub)
                self._sub = None
                log.debug("%s: unsubscribed on ROS (no reader for %g s)", self.name, self.linger)


class RobotTopic:
    """One topic the robot publishes, relayed to the gateway as it comes."""

    def __init__(self, graph: Graph, hub: Hub, e: Endpoint, ros_name: str) -> None:
        self.graph, self.hub, self.name, self.ros_name = graph, hub, e.name, ros_name
        self.cls = ros_class(e.type)
        # the robot's reliability and durability, a deeper queue here: a stall of this
        # process is then a delay, not a drop (the history depth is the reader's own)
        self.qos = copy.copy(qos_for(e.qos))
        self.qos.depth = max(self.qos.depth, QUEUE)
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

        group = MutuallyExclusiveCallbackGroup()  # in order, beside the other topics
        self.demand = OnDemand(
            graph,
            hub,
            e.name,
            lambda: graph.node.create_subscription(
                self.cls, ros_name, on_message, self.qos, callback_group=group
            ),
            LINGER_S,
        )
        graph.probe(e.name, lambda: graph.publishers(ros_name))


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
