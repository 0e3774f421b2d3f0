"""The robot's actions: checked goals forwarded, with feedback, cancel and result.

:meth:`RobotAction.accept` sends the goal to the robot's action server and waits for
its answer, so a goal the robot rejects is rejected to the client (the gateway's
``accept``), not accepted and then aborted. :meth:`RobotAction.execute` then relays the
robot's feedback, forwards a client's cancel, and ends the gateway's goal as the robot
ends its own: succeeded, canceled or aborted, with the robot's result. Several goals
run at once (one ROS goal each). When the robot's action server leaves the graph while
a goal runs, the goal ends ABORTED at once with the reason (the robot will never send
that result), rather than waiting for ever.

``settle(goal, result)`` runs before a goal ends: the robot's result and its state topics come
by different ways (a DDS topic, the action's result service), so the backend may wait
there for the state that says the same (MoveRobot: ``latest_finished_id``).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

import msgspec
from action_msgs.msg import GoalStatus
from rclpy.action.client import ActionClient

from gateway.provider import GoalHandle, Unavailable
from gateway.ros2.convert import from_ros_converter, ros_class, ros_filler
from schemas import ACTIONS, CommandError, Endpoint

from .graph import Graph

log = logging.getLogger("robot_gateway.ros2_backend")

#: Seconds the robot has to accept or reject a goal.
ACCEPT_TIMEOUT = 10.0
#: Seconds between looks at a running goal (cancel asked, server gone).
POLL = 0.02


def with_message(result_type: type[msgspec.Struct], message: str) -> msgspec.Struct:
    """A default result of ``result_type`` saying ``message`` where it has a field for it."""
    names = {f.name for f in msgspec.structs.fields(result_type)}
    return result_type(message=message) if "message" in names else result_type()


class _Forwarded:
    """A goal the robot accepted: its ROS handle, and its feedback until the gateway's
    goal takes it (feedback may come before :meth:`RobotAction.execute` runs)."""

    def __init__(self) -> None:
        self.ros: Any = None
        self.target: GoalHandle | None = None
        self.early: list[msgspec.Struct] = []
        self.lock = threading.Lock()

    def feedback(self, fb: msgspec.Struct) -> None:
        with self.lock:
            if self.target is None:
                self.early.append(fb)
                return
            target = self.target
        target.publish_feedback(fb)

    def attach(self, goal: GoalHandle) -> None:
        with self.lock:
            early, self.early = self.early, []
            self.target = goal
        for fb in early:
            goal.publish_feedback(fb)


class RobotAction:
    """One action of the robot, used through a ROS action client."""

    def __init__(
        self,
        graph: Graph,
        e: Endpoint,
        ros_name: str,
        settle: Callable[[msgspec.Struct, msgspec.Struct], None] | None = None,
    ) -> None:
        self.graph, self.name, self.ros_name = graph, e.name, ros_name
        self._settle = settle
        self.act = ACTIONS[e.type]
        cls = ros_class(e.type)
        self._goal = (cls.Goal, ros_filler(cls.Goal, self.act.Goal))
        self._read_fb = from_ros_converter(cls.Feedback, self.act.Feedback)
        self._read_result = from_ros_converter(cls.Result, self.act.Result)
        self.client: Any = ActionClient(graph.node, cls, ros_name)
        self._accepted: dict[int, _Forwarded] = {}  # id(goal Struct) -> forwarded goal
        self._running: set[_Forwarded] = set()
        self._lock = threading.Lock()
        self.sent = 0
        graph.probe(e.name, self.client.server_is_ready)

    def _feedback_struct(self, msg: Any) -> msgspec.Struct:
        fb: msgspec.Struct = msgspec.convert(self._read_fb(msg.feedback), self.act.Feedback)
        return fb

    def accept(self, goal: msgspec.Struct) -> None:
        if not self.client.server_is_ready():
            raise Unavailable(
                f"{self.name}: the robot's action server {self.ros_name} is not on the graph"
            )
        cls, fill = self._goal
        fw = _Forwarded()

        def on_feedback(msg: Any) -> None:
            try:
                fw.feedback(self._feedback_struct(msg))
            except Exception as err:
                log.warning("%s: feedback from the robot not relayed: %s", self.name, err)

        done = threading.Event()
        future = self.client.send_goal_async(fill(cls(), goal), feedback_callback=on_feedback)
        self.sent += 1
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(ACCEPT_TIMEOUT):
            raise Unavailable(
                f"{self.name}: the robot did not answer the goal in {ACCEPT_TIMEOUT:g} s"
            )
        handle = future.result()
        if handle is None or not handle.accepted:
            raise CommandError("rejected", f"the robot rejected the goal ({self.ros_name})")
        fw.ros = handle
        with self._lock:
            self._accepted[id(goal)] = fw

    def execute(self, goal: GoalHandle) -> msgspec.Struct | None:
        with self._lock:
            fw = self._accepted.pop(id(goal.goal), None)
            if fw is not None:
                self._running.add(fw)
        if fw is None:  # accept() did not run for it: cannot happen through the gateway
            return goal.abort(with_message(self.act.Result, "the goal never reached the robot"))
        try:
            return self._follow(goal, fw)
        finally:
            with self._lock:
                self._running.discard(fw)

    def _follow(self, goal: GoalHandle, fw: _Forwarded) -> msgspec.Struct | None:
        fw.attach(goal)
        done = threading.Event()
        result_future = fw.ros.get_result_async()
        result_future.add_done_callback(lambda _f: done.set())
        cancel_sent = False
        while not done.wait(POLL):
            if goal.cancel_requested and not cancel_sent:
                fw.ros.cancel_goal_async()
                cancel_sent = True
            if not self.graph.available(self.name):
                why = (
                    f"the robot's action server {self.ros_name} left the ROS graph while "
                    "the goal ran; its result will never come"
                )
                log.warning("%s: goal %s aborted: %s", self.name, goal.goal_id, why)
                return goal.abort(with_message(self.act.Result, why))
        response = result_future.result()
        result: msgspec.Struct = msgspec.convert(
            self._read_result(response.result), self.act.Result
        )
        if self._settle is not None:
            self._settle(goal.goal, result)
        if response.status == GoalStatus.STATUS_SUCCEEDED:
            return result
        if response.status == GoalStatus.STATUS_CANCELED:
            return goal.canceled(result)
        return goal.abort(result)

    def cancel_all(self) -> None:
        """Ask the robot to cancel every goal of this action that runs (the dead-man)."""
        with self._lock:
            running = list(self._running) + list(self._accepted.values())
        for fw in running:
            if fw.ros is not None:
                fw.ros.cancel_goal_async()
