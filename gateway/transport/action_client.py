"""Actions over Zenoh (WIRE.md), client side: send goals, follow their feedback and
status, cancel them, and wait for their results across as many queries as that takes.

The server side is :mod:`.action_server`.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections.abc import Callable
from typing import Any

import msgspec
import zenoh

from schemas import (
    STATUS_ACCEPTED,
    ActionType,
    CancelGoalRequest,
    CancelGoalResponse,
    GetResultRequest,
    GetResultResponse,
    GoalStatusArray,
    SendGoalResponse,
    Time,
)

from .codec import CODEC, PayloadError, format_of
from .errors import GoalRejected
from .keys import action_key
from .node import Node, ServiceError, _bytes

log = logging.getLogger("robot_gateway.actions")


class ClientGoal:
    """A goal the client sent: follow its status and feedback, cancel it, get its result."""

    def __init__(
        self,
        client: ActionClient,
        goal_id: str,
        stamp: Time,
        on_feedback: Callable[[Any], None] | None,
    ) -> None:
        self.client = client
        self.goal_id = goal_id
        self.stamp = stamp
        self.status = STATUS_ACCEPTED
        self.on_feedback = on_feedback
        self.feedback: list[Any] = []
        self._result: GetResultResponse | None = None

    def cancel(self, timeout: float = 5.0) -> CancelGoalResponse:
        return self.client.cancel(self.goal_id, timeout)

    def result(self, timeout: float | None = None, poll: float = 30.0) -> GetResultResponse:
        """Wait for the goal to end and return ``{status, result}`` with the result decoded.

        Waits across as many ``get_result`` queries as it takes (each up to ``poll``
        seconds, the server answers as soon as the goal ends); ``timeout`` None waits
        for ever, otherwise TimeoutError.
        """
        if self._result is not None:
            return self._result
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = poll if deadline is None else min(poll, deadline - time.monotonic())
            if left <= 0:
                raise TimeoutError(f"goal {self.goal_id} did not end within {timeout:g} s")
            try:
                raw = self.client.node.query(
                    self.client.key("get_result"),
                    _RawResult,
                    GetResultRequest(goal_id=self.goal_id),
                    left,
                )
            except TimeoutError:
                continue
            fmt = self.client.node.output_format
            result = CODEC.decode(bytes(raw.result), self.client.action.Result, fmt)
            self._result = GetResultResponse(status=raw.status, result=result)
            self.status = raw.status
            return self._result


class _RawResult(msgspec.Struct):
    status: int = 0
    result: msgspec.Raw = msgspec.Raw(b"\x80")


class _RawFeedback(msgspec.Struct):
    goal_id: str = ""
    feedback: msgspec.Raw = msgspec.Raw(b"\x80")


class ActionClient:
    """Send goals to one action.

    >>> client = ActionClient(node, "/control/move_robot_sim", MoveRobot)   # doctest: +SKIP
    >>> goal = client.send_goal(MoveRobot_Goal(type="StopMove", motion_group="WholeBody"))
    >>> goal.result(timeout=10).result.success
    """

    def __init__(self, node: Node, name: str, action: ActionType) -> None:
        self.node = node
        self.name = name
        self.action = action
        self._goals: dict[str, ClientGoal] = {}
        self._lock = threading.Lock()
        self._subs = [
            node.session.declare_subscriber(self.key("feedback"), self._on_feedback),
            node.session.declare_subscriber(self.key("status"), self._on_status),
        ]
        for s in self._subs:
            node._keep(s)

    def key(self, part: str) -> str:
        return action_key(self.name, part, self.node.namespace)

    def send_goal(
        self,
        goal: msgspec.Struct,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float = 5.0,
        goal_id: str | None = None,
    ) -> ClientGoal:
        """Send a goal; raises GoalRejected with the server's reason if not accepted."""
        goal_id = goal_id or uuid.uuid4().hex
        fmt = self.node.output_format
        handle = ClientGoal(self, goal_id, Time(), on_feedback)
        with self._lock:
            self._goals[goal_id] = handle
        req = {"goal_id": goal_id, "goal": msgspec.Raw(CODEC.encode(goal, fmt))}
        try:
            resp = self.node.query(self.key("send_goal"), SendGoalResponse, req, timeout)
        except (TimeoutError, ServiceError):
            with self._lock:
                self._goals.pop(goal_id, None)
            raise
        if not resp.accepted:
            with self._lock:
                self._goals.pop(goal_id, None)
            raise GoalRejected(resp.message)
        handle.stamp = resp.stamp
        return handle

    def cancel(self, goal_id: str = "", timeout: float = 5.0) -> CancelGoalResponse:
        return self.node.query(
            self.key("cancel_goal"), CancelGoalResponse, CancelGoalRequest(goal_id=goal_id), timeout
        )

    def _on_feedback(self, sample: zenoh.Sample) -> None:
        body = _bytes(sample.payload)
        fmt = format_of(str(sample.encoding), body)
        try:
            fb = CODEC.decode(body, _RawFeedback, fmt)
            with self._lock:
                h = self._goals.get(fb.goal_id)
            if h is None:
                return
            value = CODEC.decode(bytes(fb.feedback), self.action.Feedback, fmt)
        except PayloadError as e:
            log.warning("%s: bad feedback: %s", self.name, e.message)
            return
        h.feedback.append(value)
        if h.on_feedback is not None:
            try:
                h.on_feedback(value)
            except Exception:
                log.exception("%s: feedback callback failed", self.name)

    def _on_status(self, sample: zenoh.Sample) -> None:
        body = _bytes(sample.payload)
        try:
            arr = CODEC.decode(body, GoalStatusArray, format_of(str(sample.encoding), body))
        except PayloadError:
            return
        with self._lock:
            for st in arr.status_list:
                h = self._goals.get(st.goal_id)
                if h is not None and h._result is None:
                    h.status = st.status
