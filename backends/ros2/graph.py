"""The backend's ROS 2 node on the robot's graph, and what it discovers there.

One rclpy context of its own (``domain_id`` from ``--ros-domain-id``, else
``ROS_DOMAIN_ID``), one node, a multi-threaded executor spinning it on a thread of its
own, and a watcher that looks at the graph every ``period`` seconds: which of the
robot's publishers, subscribers, servers and action servers are discovered, and which
nodes are there. Relays register a ``probe`` per endpoint (is its other end there?) and
the watcher calls ``on_change(name, available, nodes)`` when the answer changes after
the first look (``nodes``: those that left, or came, since the look before), so
``_gateway/info`` and ``_gateway/events`` follow the graph.

How soon a vanished node is noticed is the DDS lease of *that* node's participant: a
node that ends cleanly says goodbye at once; a killed one is dropped when its lease runs
out (Fast DDS: 20 s by default; ``examples/ros2/fastdds_short_lease.xml`` sets 1 s).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Final

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node as RosNode

log = logging.getLogger("robot_gateway.ros2_backend")

#: How rmw names a node whose name it does not know (yet, or any more).
UNKNOWN_NODE: Final = "_NODE_NAME_UNKNOWN_"
#: Seconds between two looks at the graph.
PERIOD = 0.1
#: Seconds after a node came or went during which every look probes every endpoint.
SETTLE_S = 5.0
#: Seconds between two probes of every endpoint otherwise.
FULL_PERIOD = 1.0

#: Is the other end of an endpoint there: a bool, or the names of the nodes that are
Probe = Callable[[], "bool | frozenset[str]"]
OnChange = Callable[[str, bool, frozenset[str]], None]


class GraphError(RuntimeError):
    """The backend cannot join the robot's ROS 2 graph (rclpy's reason in the message)."""


def _executor(context: Context, threads: int) -> Executor:
    """rclpy's EventsExecutor (C++, events from the middleware) where this rclpy has it,
    else a MultiThreadedExecutor of ``threads``.

    The front gateway subscribes to the robot's topics it relays and is a client of every
    service and action (about 150 entities): the MultiThreadedExecutor rebuilds its wait
    set from all of them in Python for each callback it runs, and fell behind the
    stand-in's 800 messages a second (joint feedback 530 ms late and a third of it lost
    at a load of 8; 1.5 ms and 99 % with the EventsExecutor in the same minutes,
    docs/performance.md). No callback of this backend blocks (calls and goals wait on
    their futures in Zenoh's threads), so one executor thread serves them all."""
    try:
        from rclpy.experimental.events_executor import EventsExecutor
    except ImportError:  # an rclpy before Jazzy's
        return MultiThreadedExecutor(num_threads=threads, context=context)
    return EventsExecutor(context=context)


class Graph:
    """An rclpy node on the robot's graph (``namespace`` prefixes every ROS name)."""

    def __init__(
        self,
        *,
        domain_id: int | None = None,
        node_name: str = "robot_gateway_backend",
        namespace: str = "",
        period: float = PERIOD,
        threads: int = 4,
    ) -> None:
        if domain_id is not None and not 0 <= domain_id <= 232:
            raise ValueError(f"domain_id must be in 0..232 (ROS 2's range), got {domain_id}")
        if period <= 0:
            raise ValueError(f"period must be > 0 s, got {period}")
        ns = namespace.strip("/")
        if ns and not all(p.isidentifier() for p in ns.split("/")):
            raise ValueError(
                f"namespace {namespace!r}: ROS names are letters, digits and underscores"
            )
        self.prefix = f"/{ns}" if ns else ""
        self.context = Context()
        try:
            rclpy.init(context=self.context, domain_id=domain_id)
            self.node = RosNode(node_name, context=self.context)
        except Exception as e:
            raise GraphError(f"cannot join the ROS 2 graph: {e}") from e
        self.domain_id = self.context.get_domain_id()
        self.own = f"{self.node.get_namespace().rstrip('/')}/{self.node.get_name()}"
        self.period = period
        self._probes: dict[str, Probe] = {}
        self._state: dict[str, bool] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._tasks: list[Callable[[], None]] = []
        self.nodes: frozenset[str] = frozenset()
        self._looked = False
        self._changed_at = self._probed_at = 0.0
        self._nodes_of: dict[str, frozenset[str]] = {}
        self.on_change: OnChange | None = None
        self.executor = _executor(self.context, threads)
        self.executor.add_node(self.node)
        self._spinner = threading.Thread(target=self._spin, name="ros2-backend-spin", daemon=True)
        self._watcher = threading.Thread(target=self._watch, name="ros2-backend-graph", daemon=True)

    def ros_name(self, name: str) -> str:
        return self.prefix + name

    def probe(self, name: str, probe: Probe) -> None:
        """Follow ``probe()`` for endpoint ``name`` (plain name)."""
        with self._lock:
            self._probes[name] = probe
            self._state[name] = False

    def every_look(self, task: Callable[[], None]) -> None:
        """Run ``task()`` at each look at the graph (lazy subscriptions, goal checks)."""
        self._tasks.append(task)

    def available(self, name: str) -> bool:
        return self._state.get(name, False)

    def publishers(self, topic: str) -> frozenset[str]:
        """The nodes publishing ``topic`` on the robot's graph (this one left out)."""
        return self._others(self.node.get_publishers_info_by_topic(topic))

    def subscribers(self, topic: str) -> frozenset[str]:
        """The nodes subscribing ``topic`` on the robot's graph (this one left out)."""
        return self._others(self.node.get_subscriptions_info_by_topic(topic))

    def _others(self, infos: list[Any]) -> frozenset[str]:
        names = (f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)
        return frozenset(n for n in names if n != self.own)

    # --- life ---------------------------------------------------------------------------

    def start(self) -> None:
        self.look()  # what is there already, before the gateway answers info
        self._spinner.start()
        self._watcher.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except ExternalShutdownException:
                return
            except Exception:  # one callback's failure must not end the node
                if self._stop.is_set():
                    return  # closing: rclpy's handles go away under the executor
                log.exception("a ROS callback failed")

    def _watch(self) -> None:
        while not self._stop.wait(self.period):
            try:
                self.look()
            except Exception:  # rclpy shutting down under us: the next look retries
                if self._stop.is_set():
                    return
                log.debug("a look at the graph failed", exc_info=True)

    def look(self) -> None:
        """One look at the graph: nodes, then every endpoint's probe, then the tasks."""
        names = self.node.get_node_names_and_namespaces()
        nodes = frozenset(f"{ns.rstrip('/')}/{n}" for n, ns in names) - {self.own}
        gone, came = self.nodes - nodes, nodes - self.nodes
        self.nodes = nodes
        now_s = time.monotonic()
        if gone or came:
            self._changed_at = now_s
        # every endpoint's probe costs a graph query (about 60 of them): at each look
        # while the nodes changed lately (endpoints are discovered after their node),
        # else once a second (an endpoint that comes or goes with its node unchanged)
        if now_s - self._changed_at > SETTLE_S and now_s - self._probed_at < FULL_PERIOD:
            for task in self._tasks:
                task()
            return
        self._probed_at = now_s
        changes = []
        with self._lock:
            probes = list(self._probes.items())
        for name, probe in probes:
            try:
                seen = probe()
            except Exception:
                seen = False
            now = bool(seen)
            if now != self._state.get(name):
                self._state[name] = now
                changes.append((name, now))
            if isinstance(seen, frozenset):
                # a node killed without a goodbye keeps its endpoints until its lease
                # ends, but rmw may name it _NODE_NAME_UNKNOWN_ meanwhile: the event
                # that it left names the node as it was last known
                named = frozenset(n for n in seen if UNKNOWN_NODE not in n)
                if named:
                    self._nodes_of[name] = named
        if self.on_change is not None and self._looked:  # the first look is the start
            for name, now in changes:
                # the nodes that served it, where the graph says (topics), else those
                # that left or came since the last look
                known = self._nodes_of.get(name, frozenset())
                self.on_change(name, now, (known or gone) if not now else (known or came))
        self._looked = True
        for task in self._tasks:
            task()

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        for t in (self._watcher, self._spinner):
            if t.is_alive():
                t.join(timeout=2)
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        if self.context.ok():
            rclpy.shutdown(context=self.context)
