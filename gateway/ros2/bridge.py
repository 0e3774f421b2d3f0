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
from collections.abc import Callable, Sequence
from typing import Any

import msgspec
import rclpy
from rclpy.action.server import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node as RosNode
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions

from gateway.client import Robot, connect
from gateway.transport import CODEC, ActionClient, GoalRejected, PayloadError, ServiceError
from gateway.transport.action_client import ClientGoal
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
from schemas.catalog import ROS_BEST_EFFORT

from .convert import (
    InterfaceMissing,
    fill_ros,
    from_ros,
    from_ros_converter,
    ros_class,
    to_ros,
    wire_view,
)
from .qos_events import quiet_publisher, quiet_subscription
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
#: Seconds the bridge gives the gateway, on close, to confirm the cancels of the goals it
#: carries; a ROS goal still running then is aborted anyway (its ROS client gets a result
#: within a second of SIGINT/SIGTERM).
CLOSE_GOALS_S = 0.6
#: Seconds the bridge spins on close, at most, for rclpy to send those results.
FLUSH_S = 0.3
#: A goal's last feedback and its result cross Zenoh on different paths (a publication,
#: a query's reply), so the result may come first; feedback published once the ROS goal
#: has ended is dropped. The result waits until no feedback came for FEEDBACK_QUIET_S,
#: at most FEEDBACK_SETTLE_S (a ROS client missed a ChangeSystemMode's 100 % at load 12).
FEEDBACK_QUIET_S = 0.05
FEEDBACK_SETTLE_S = 0.5


def qos_for(kind: str) -> QoSProfile:
    return qos_profile_sensor_data if kind in ROS_BEST_EFFORT else RELIABLE


def _settle_feedback(zgoal: ClientGoal) -> None:
    """Wait for the feedback still on its way once ``zgoal``'s result came (see
    FEEDBACK_QUIET_S): until none came for FEEDBACK_QUIET_S, at most FEEDBACK_SETTLE_S."""
    deadline = time.monotonic() + FEEDBACK_SETTLE_S
    seen, quiet_from = len(zgoal.feedback), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.01)
        n = len(zgoal.feedback)
        if n != seen:
            seen, quiet_from = n, time.monotonic()
        elif time.monotonic() - quiet_from >= FEEDBACK_QUIET_S:
            return


class Bridge:
    """Serve the gateway at ``connect`` (namespace ``namespace``) on ROS 2."""

    def __init__(
        self,
        connect_to: Sequence[str] = ("tcp/127.0.0.1:7447",),
        namespace: str = "",
        timeout: float = 30.0,
        node_name: str = "robot_gateway",
        args: list[str] | None = None,
        stop_on_loss: bool = True,
    ) -> None:
        # the bridge carries other clients' goals and commands: when it dies (SIGKILL, a
        # cut link) the gateway stops what it was carrying, as for any client with the
        # dead-man token (docs/wire.md, "Dead-man")
        self.robot: Robot = connect(
            list(connect_to), namespace=namespace, timeout=timeout, stop_on_loss=stop_on_loss
        )
        self._owns_rclpy = not rclpy.ok()
        if self._owns_rclpy:
            # the process's owner handles SIGINT/SIGTERM and calls close(), which ends the
            # goals first: rclpy's own handlers would shut the context down under them,
            # and their ROS clients would never get a result
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        self._ros_ns = f"/{namespace}" if namespace else ""
        self.node = RosNode(node_name)
        self.group = ReentrantCallbackGroup()
        self.served: dict[str, str] = {}
        self.skipped: dict[str, str] = {}
        self._keep: list[Any] = []
        self._lazy: list[LazyTopic] = []
        self._latched: list[LatchedTopic] = []
        self._stop = threading.Event()
        self._closing = threading.Event()
        #: every ROS goal in flight, of every action: ROS goal id -> (action, Zenoh goal)
        self._goals: dict[bytes, tuple[str, ClientGoal | None]] = {}
        self._goals_lock = threading.Lock()
        self._goals_idle = threading.Condition(self._goals_lock)
        self._cancelers: list[Callable[[], list[ClientGoal]]] = []
        self._spinner: threading.Thread | None = None
        self._close_deadline = 0.0
        self._close_reason = ""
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
        best_effort = self.best_effort_topics()
        if best_effort:
            log.info(
                "best effort (sensor data QoS: a subscriber asking for reliable gets nothing): %s",
                ", ".join(best_effort),
            )
        if self.robot.stop_on_loss_token:
            log.info(
                "dead-man: %s (if this bridge dies, the robot stops what it carried; "
                "--no-stop-on-loss turns it off)",
                self.robot.stop_on_loss_token,
            )
        self.executor = MultiThreadedExecutor(num_threads=8)
        self.executor.add_node(self.node)
        self._watcher = threading.Thread(target=self._watch, name="ros2-bridge-watch", daemon=True)
        self._watcher.start()

    def ros_name(self, name: str) -> str:
        return self._ros_ns + name

    def best_effort_topics(self) -> list[str]:
        """The bridged topics published best effort (sensor data QoS), by ROS name: a ROS
        subscriber with the default (reliable) QoS is not matched with them."""
        return sorted(self.ros_name(n) for n in self.served if BY_NAME[n].ros_best_effort)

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
        pub = self.node.create_publisher(
            cls, self.ros_name(name), qos, event_callbacks=quiet_publisher()
        )
        view = wire_view(struct)  # decoded without copies or second checks
        self._lazy.append(LazyTopic(self, name, pub, cls, view))

    def _topic_in(self, name: str, cls: Any, struct: type[msgspec.Struct], qos: QoSProfile) -> None:
        zpub = self.robot.node.publisher(name, "command")

        convert = from_ros_converter(cls, struct)
        encode = CODEC.encode

        def on_ros(msg: Any) -> None:
            zpub.put_bytes(encode(convert(msg)))

        self._keep.append(
            # a group of its own: one command at a time, in order (the reentrant group
            # ran a topic's messages on several threads at once: a stream's last frames
            # or a zero cmd_vel overtaken by the ones before them)
            self.node.create_subscription(
                cls,
                self.ros_name(name),
                on_ros,
                qos,
                callback_group=MutuallyExclusiveCallbackGroup(),
                event_callbacks=quiet_subscription(),
            )
        )

    def _service(self, name: str, cls: Any, type_name: str) -> None:
        srv = SERVICES[type_name]
        key = self.robot.node.key(name)

        read = from_ros_converter(cls.Request, srv.Request)

        says_failed = hasattr(cls.Response(), "success")

        def on_call(request: Any, response: Any) -> Any:
            req = read(request)
            try:
                reply = self.robot.node.query(key, srv.Response, req, timeout=30)
            except (ServiceError, PayloadError, TimeoutError) as e:
                code = getattr(e, "code", "timeout")
                text = getattr(e, "message", str(e))
                if says_failed:
                    response.success = False
                    if hasattr(response, "message"):
                        response.message = f"[{code}] {text}"
                    log.warning("%s: %s", name, text)
                else:
                    self._refused_unseen(name, code, text)
                return response
            fill_ros(response, reply)
            if not says_failed and getattr(reply, "success", True) is False:
                self._refused_unseen(name, "refused", getattr(reply, "message", ""))
            return response

        self._keep.append(
            self.node.create_service(cls, self.ros_name(name), on_call, callback_group=self.group)
        )

    def _refused_unseen(self, name: str, code: str, text: str) -> None:
        """A refusal the ROS response type cannot carry (std_srvs/Empty, SetProperty's
        lone ``request_id``, which is 0 then: ruling 25): ROS 2 services have no error
        status, so the bridge logs it and records it on ``_gateway/events`` (source the
        endpoint, ``code`` the gateway's, or ``refused`` for a reply that said ``success =
        false``), where a client can read it."""
        self.robot.node.report(
            name, code, f"{text} (the ROS response cannot say so)", level="warning"
        )

    def _action(self, name: str, cls: Any, act: ActionType) -> None:
        client = ActionClient(self.robot.node, name, act)
        pending: dict[int, ClientGoal] = {}  # id(ROS goal request) -> the Zenoh goal, until it runs
        running: dict[bytes, ClientGoal] = {}  # ROS goal id -> the Zenoh goal, while it runs
        lock = threading.Lock()

        def on_goal(goal_request: Any) -> GoalResponse:
            if self._closing.is_set():
                log.info("%s: goal rejected: the bridge is shutting down", name)
                return GoalResponse.REJECT
            try:  # the goal goes as builtins: the gateway checks it, as a Zenoh one
                zgoal = client.send_goal(from_ros(goal_request, act.Goal))  # type: ignore[arg-type]
            except (GoalRejected, PayloadError, TimeoutError, ServiceError) as e:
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
            with self._goals_lock:
                self._goals[uuid] = (name, zgoal)
            try:
                return run(goal_handle, zgoal)
            finally:
                with lock:
                    running.pop(uuid, None)
                with self._goals_lock:
                    self._goals.pop(uuid, None)
                    self._goals_idle.notify_all()

        def run(goal_handle: Any, zgoal: ClientGoal | None) -> Any:
            result_cls = cls.Result
            if zgoal is None:
                goal_handle.abort()
                return result_cls()
            if self._closing.is_set():  # accepted just as the bridge began to close
                zgoal.cancel(timeout=CLOSE_GOALS_S)
            early = list(zgoal.feedback)  # what came before this callback ran
            zgoal.on_feedback = lambda fb: goal_handle.publish_feedback(to_ros(fb, cls.Feedback))
            for fb in early:
                goal_handle.publish_feedback(to_ros(fb, cls.Feedback))
            while not zgoal.wait(0.05):
                if self._closing.is_set() and time.monotonic() > self._close_deadline:
                    # the gateway did not confirm the cancel in time: the ROS client
                    # still gets its result (the cancel went; the dead-man backs it)
                    log.warning(
                        "%s: goal aborted: %s (no result from the gateway)",
                        name,
                        self._close_reason,
                    )
                    goal_handle.abort()
                    return result_cls()
            _settle_feedback(zgoal)
            res = zgoal.result()
            out = to_ros(res.result, result_cls)
            if res.status == STATUS_SUCCEEDED:
                goal_handle.succeed()
            elif self._closing.is_set():
                log.warning("%s: goal aborted: %s", name, self._close_reason)
                goal_handle.abort()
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

        def cancel_all() -> list[ClientGoal]:
            with lock:
                return [*pending.values(), *running.values()]

        self._cancelers.append(cancel_all)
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
        pub = self.node.create_publisher(
            cls, self.ros_name("/robot_description"), LATCHED, event_callbacks=quiet_publisher()
        )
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
        self._spinner = t
        return t

    def _watch(self) -> None:
        """Follow the ROS subscribers: a Zenoh subscription only while one exists."""
        while not self._stop.wait(WATCH_PERIOD):
            for topic in self._lazy:
                try:
                    topic.update()
                except Exception:  # a shutting-down rclpy or Zenoh: the next look retries
                    log.debug("%s: subscription update failed", topic.name, exc_info=True)

    def end_goals(self, reason: str = "the bridge is shutting down") -> int:
        """Cancel every goal the bridge carries on the gateway (the robot stops) and end
        each ROS goal (ABORTED, ``reason`` in the log), within :data:`CLOSE_GOALS_S`;
        new goals are refused from now on. Returns the number of goals ended. The
        executor must still spin (:meth:`close` calls this first)."""
        self._close_reason = reason
        self._close_deadline = time.monotonic() + CLOSE_GOALS_S
        self._closing.set()
        zgoals = [g for cancel_all in self._cancelers for g in cancel_all()]
        for g in zgoals:  # one query each, at once; the answers come as they come
            threading.Thread(target=_cancel_quietly, args=(g,), daemon=True).start()
        deadline = self._close_deadline + 0.2
        with self._goals_lock:
            n = len(self._goals)
            while self._goals and time.monotonic() < deadline:
                self._goals_idle.wait(0.02)
        if zgoals or n:
            log.info("ended %d goals: %s", max(n, len(zgoals)), reason)
        return max(n, len(zgoals))

    def close(self, reason: str = "the bridge is shutting down") -> None:
        """Stop serving: first end every goal the bridge carries (:meth:`end_goals`), so
        that the robot stops and each ROS client gets its result; every thread the bridge
        started ends before this returns."""
        if self._stop.is_set():
            return
        t0 = time.monotonic()
        if self._goals or any(c() for c in self._cancelers):
            self.end_goals(reason)
            self._flush_results()
        t1 = time.monotonic()
        self._closing.set()
        self._stop.set()
        if self._spinner is not None and self._spinner is not threading.current_thread():
            self._spinner.join(timeout=1)  # its spin_once returns within 0.1 s
        self._watcher.join(timeout=2)
        for topic in self._lazy:
            topic.stop()
        for latched in self._latched:
            latched.stop()
        t2 = time.monotonic()
        for k in self._keep:
            try:
                if hasattr(k, "undeclare"):
                    k.undeclare()
                elif hasattr(k, "destroy"):
                    k.destroy()
            except Exception:
                pass
        t3 = time.monotonic()
        self.executor.shutdown(timeout_sec=2.0)
        t4 = time.monotonic()
        self.node.destroy_node()
        self.robot.close()
        if self._owns_rclpy and rclpy.ok():
            rclpy.shutdown()
        log.info(
            "closed in %.3f s (goals %.3f, topics %.3f, ROS entities %.3f, executor %.3f, "
            "node and Zenoh %.3f)",
            time.monotonic() - t0,
            t1 - t0,
            t2 - t1,
            t3 - t2,
            t4 - t3,
            time.monotonic() - t4,
        )

    def _flush_results(self) -> None:
        """Spin until rclpy has sent the results of the goals just ended (their
        get_result responses go out from the executor), at most ``FLUSH_S``."""
        deadline = time.monotonic() + FLUSH_S
        servers = [k for k in self._keep if isinstance(k, ActionServer)]
        while time.monotonic() < deadline:
            # a result once set is sent by a task the executor runs on a next spin
            if not any(_unsent_results(a) for a in servers) and not _tasks_left(self.executor):
                return
            time.sleep(0.005)
        log.warning("some ROS results may not have gone out within %.1f s", FLUSH_S)

    def __enter__(self) -> Bridge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _cancel_quietly(goal: ClientGoal) -> None:
    try:
        goal.cancel(timeout=CLOSE_GOALS_S)
    except Exception as e:  # the gateway went away: its dead-man stops the robot anyway
        log.warning("cancel of goal %s failed: %s", goal.goal_id, e)


def _unsent_results(server: Any) -> bool:
    """Whether ``server`` still has a result to send to a client waiting for it."""
    futures = getattr(server, "_result_futures", {})
    return any(not f.done() for f in futures.values())


def _tasks_left(executor: Any) -> bool:
    """Whether rclpy's executor has a task not yet done (such as sending a result)."""
    tasks: list[Any] = list(getattr(executor, "_tasks", None) or ())  # no public view
    return any(not t[0].done() for t in tasks)


def _static_frames(msg: Any) -> tuple[Any, ...]:
    """What a static frame tree says, stamps aside."""
    out = []
    for t in msg.transforms:
        tr, r = t.transform.translation, t.transform.rotation
        out.append((t.header.frame_id, t.child_frame_id, tr.x, tr.y, tr.z, r.x, r.y, r.z, r.w))
    return tuple(out)
