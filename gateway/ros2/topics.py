"""The bridge's ROS publishers of the robot's topics: lazy ones and latched ones.

* :class:`LazyTopic`: a ROS publisher declared at start-up, fed by a Zenoh subscription
  that exists only while a ROS subscriber does (the bridge polls the counts);
* :class:`LatchedTopic`: what ROS expects latched (``/tf_static``: transient local,
  depth 1): subscribed on Zenoh for the bridge's whole life, so that a late ROS subscriber
  finds the last message waiting, and published to ROS only when its content changes
  (the gateway repeats its static frames every second, as Zenoh has no latching).

Each topic's decoders and converter are built once (:mod:`.convert`); a sample crosses as
decode, one generated function, publish.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Callable, Hashable
from typing import Any

import msgspec
from rclpy.qos import QoSProfile

from gateway.transport import CODEC, format_of

from .convert import ros_filler, wire_view
from .qos_events import quiet_publisher

log = logging.getLogger("robot_gateway.ros2")


class LazyTopic:
    """A topic from the robot: its ROS publisher, and a Zenoh subscriber while needed."""

    def __init__(
        self,
        bridge: Any,
        name: str,
        pub: Any,
        cls: Any,
        struct: type[msgspec.Struct],
    ) -> None:
        self.bridge, self.name, self.pub = bridge, name, pub
        self.key = bridge.robot.node.key(name)
        self.sub: Any = None
        self.failed = 0
        publish = pub.publish
        decoders = {f: CODEC.decoder(struct, f) for f in ("msgpack", "json")}
        fill = ros_filler(cls, struct)
        # One ROS message per topic, filled in place: publish() serializes it before it
        # returns, so the next sample may reuse it; a sample that finds it in use (Zenoh
        # delivering from two threads at once) gets a message of its own.
        reused = cls()
        in_use = threading.Lock()

        def on_sample(sample: Any) -> None:
            body = sample.payload.to_bytes()
            try:
                msg = decoders[format_of(str(sample.encoding), body)].decode(body)
                if in_use.acquire(blocking=False):
                    try:
                        publish(fill(reused, msg))
                    finally:
                        in_use.release()
                else:
                    publish(fill(cls(), msg))
            except Exception:
                if not self.failed:  # once, not at the topic's rate
                    log.exception("%s: could not bridge a sample to ROS", name)
                self.failed += 1

        self._on_sample = on_sample
        self._lock = threading.Lock()

    def update(self) -> None:
        wanted = self.pub.get_subscription_count() > 0
        with self._lock:
            if wanted and self.sub is None and not self.bridge._stop.is_set():
                self.sub = self.bridge.robot.node.session.declare_subscriber(
                    self.key, self._on_sample
                )
                log.debug("%s: a ROS subscriber appeared: subscribed on Zenoh", self.name)
            elif not wanted and self.sub is not None:
                self.sub.undeclare()
                self.sub = None
                log.debug("%s: no ROS subscriber left: unsubscribed on Zenoh", self.name)

    def stop(self) -> None:
        with self._lock:
            if self.sub is not None:
                with contextlib.suppress(Exception):  # Zenoh may be closing already
                    self.sub.undeclare()
                self.sub = None


class LatchedTopic:
    """A topic published to ROS latched (transient local) from its Zenoh key; ``content``
    gives what makes a message news (a repeat with only new stamps is not)."""

    def __init__(
        self,
        bridge: Any,
        name: str,
        cls: Any,
        struct: type[msgspec.Struct],
        qos: QoSProfile,
        content: Callable[[Any], Hashable],
    ) -> None:
        self.name = name
        self.pub = bridge.node.create_publisher(
            cls, bridge.ros_name(name), qos, event_callbacks=quiet_publisher()
        )
        self.published = 0
        view = wire_view(struct)
        decoders = {f: CODEC.decoder(view, f) for f in ("msgpack", "json")}
        fill = ros_filler(cls, view)
        last: list[Hashable] = []
        lock = threading.Lock()

        def on_sample(sample: Any) -> None:
            body = sample.payload.to_bytes()
            try:
                msg = decoders[format_of(str(sample.encoding), body)].decode(body)
                key = content(msg)
                with lock:  # in order, and one publish per change
                    if last and last[0] == key:
                        return
                    last[:] = [key]
                    self.pub.publish(fill(cls(), msg))
                    self.published += 1
            except Exception:
                log.exception("%s: could not bridge a sample to ROS", name)

        self.sub: Any = bridge.robot.node.session.declare_subscriber(
            bridge.robot.node.key(name), on_sample
        )

    def stop(self) -> None:
        with contextlib.suppress(Exception):  # Zenoh may be closing already
            self.sub.undeclare()
