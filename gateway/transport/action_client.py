"""Actions over Zenoh (docs/wire.md), client side: send goals, follow their feedback and
status, cancel them, and learn their results.

From the moment a goal is accepted, its result is asked for with a ``get_result`` query
that the server holds until the goal ends; the query is made without blocking (Zenoh
calls back), so waiting costs no thread. A query that ends without an answer is asked
again: at once after a long hold, otherwise after a back-off (50 ms doubling to 1 s), so
a gateway that is away costs about one query a second per goal, not a busy loop.

The server side is :mod:`.action_server`.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Protocol

import msgspec
import zenoh

from schemas import (
    STATUS_ACCEPTED,
    TERMINAL,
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
from .errors import GatewayError, GatewayLost, GoalRejected, GoalUnknown, ServiceError, Timeout
from .keys import action_key
from .node import Node, _bytes

log = logging.getLogger("robot_gateway.actions")

#: How long one get_result query is held by the server before it is asked again.
POLL_S = 30.0
BACKOFF_MIN_S = 0.05
BACKOFF_MAX_S = 1.0


class Presence(Protocol):
    """What a client knows of the gateway (``gateway.client``'s connection): whether it
    is there now, and an ``epoch`` that changes each time a gateway (re)appears."""

    @property
    def epoch(self) -> int: ...

    def alive(self) -> bool: ...


class ClientGoal:
    """A goal the client sent: its status and feedback, cancel, and its result."""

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
        self.epoch = client.presence.epoch if client.presence is not None else 0
        self._result: GetResultResponse | None = None
        self._error: GatewayError | None = None
        self._done = threading.Event()
        self._callbacks: list[Callable[[ClientGoal], None]] = []
        self._lock = threading.Lock()
        self._asked_at = 0.0
        self._backoff = BACKOFF_MIN_S

    # --- the caller's side ------------------------------------------------------------

    def done(self) -> bool:
        """True once the result (or the reason there will be none) is known."""
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` seconds (None: for ever) for the end; True if it ended."""
        return self._done.wait(timeout)

    def cancel(self, timeout: float = 5.0) -> CancelGoalResponse:
        return self.client.cancel(self.goal_id, timeout)

    def result(self, timeout: float | None = None) -> GetResultResponse:
        """Wait for the goal to end and return ``{status, result}`` with the result decoded.

        ``timeout`` None waits for ever. Raises Timeout when the goal is still running at
        the timeout, GatewayLost when the gateway went away meanwhile (its outcome is then
        unknown), GoalUnknown when the gateway came back without knowing the goal.
        """
        if not self._done.wait(timeout):
            raise self.client._timeout_error(self, timeout)
        if self._error is not None:
            raise self._error
        assert self._result is not None
        return self._result

    def add_done_callback(self, fn: Callable[[ClientGoal], None]) -> None:
        """Call ``fn(goal)`` when the goal ends (at once if it has): on Zenoh's thread."""
        with self._lock:
            if not self._done.is_set():
                self._callbacks.append(fn)
                return
        fn(self)

    # --- learning the result ----------------------------------------------------------

    def _ask(self) -> None:
        if self._done.is_set() or self.client.node.closed:
            return
        self._asked_at = time.monotonic()
        try:
            self.client.node.query_callback(
                self.client.key("get_result"),
                GetResultRequest(goal_id=self.goal_id),
                self._on_reply,
                self._on_asked,
                self.client.poll,
            )
        except zenoh.ZError:  # the session is closing
            return

    def _on_reply(self, reply: zenoh.Reply) -> None:
        try:
            raw = Node.decode_reply(reply, _RawResult)
            if raw is None:
                return
            assert reply.ok is not None  # decode_reply raised for an err
            fmt = format_of(str(reply.ok.encoding), _bytes(reply.ok.payload))
            result = CODEC.decode(bytes(raw.result), self.client.action.Result, fmt)
        except ServiceError as e:
            if e.code == "unknown_goal":
                self._fail(self._unknown())
            else:
                self._fail(e)
            return
        except PayloadError as e:
            self._fail(e)
            return
        self.status = raw.status
        self._end(GetResultResponse(status=raw.status, result=result), None)

    def _unknown(self) -> GoalUnknown:
        p = self.client.presence
        if p is not None and p.epoch != self.epoch:
            return GoalUnknown(
                "unknown_after_restart",
                f"goal {self.goal_id} on {self.client.name}: the gateway restarted while it "
                "ran, so its outcome is unknown; read the robot's state before going on",
            )
        return GoalUnknown("unknown_goal", f"goal {self.goal_id}: the gateway no longer knows it")

    def _on_asked(self) -> None:
        """The query ended: ask again, at once after a long hold, else after a back-off."""
        if self._done.is_set():
            return
        if time.monotonic() - self._asked_at >= 0.9 * self.client.poll:
            delay, self._backoff = 0.0, BACKOFF_MIN_S
        else:
            delay, self._backoff = self._backoff, min(2 * self._backoff, BACKOFF_MAX_S)
        self.client.node.scheduler.call_later(delay, self._ask)

    def _fail(self, error: GatewayError) -> None:
        self._end(None, error)

    def _end(self, result: GetResultResponse | None, error: GatewayError | None) -> None:
        with self._lock:
            if self._done.is_set():
                return
            self._result, self._error = result, error
            self._done.set()
            callbacks, self._callbacks = self._callbacks, []
        self.client._forget(self.goal_id)
        for fn in callbacks:
            try:
                fn(self)
            except Exception:
                log.exception("%s: done callback failed", self.client.name)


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

    ``poll``: how long each held get_result query lasts. ``presence`` (the SDK's
    connection) lets a goal tell a gateway that went away (GatewayLost) or restarted
    (GoalUnknown) from one that is merely slow (Timeout).
    """

    def __init__(
        self,
        node: Node,
        name: str,
        action: ActionType,
        presence: Presence | None = None,
        poll: float = POLL_S,
    ) -> None:
        self.node = node
        self.poll = poll
        self.name = name
        self.action = action
        self.presence = presence
        self._goals: dict[str, ClientGoal] = {}
        self._ended: OrderedDict[str, ClientGoal] = OrderedDict()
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
            self._forget(goal_id)
            raise
        if not resp.accepted:
            self._forget(goal_id)
            raise GoalRejected(resp.code or "rejected", resp.message, resp.field)
        handle.stamp = resp.stamp
        handle._ask()
        return handle

    def cancel(self, goal_id: str = "", timeout: float = 5.0) -> CancelGoalResponse:
        return self.node.query(
            self.key("cancel_goal"), CancelGoalResponse, CancelGoalRequest(goal_id=goal_id), timeout
        )

    def pending(self) -> list[ClientGoal]:
        """The goals sent that have not ended yet."""
        with self._lock:
            return list(self._goals.values())

    def fail_all(self, error: GatewayError) -> None:
        """End every pending goal with ``error`` (the gateway is gone for good)."""
        for g in self.pending():
            g._fail(error)

    def _forget(self, goal_id: str) -> None:
        """A goal ended: it stays a little while in ``_ended``, for feedback that comes
        after the result (another channel), then goes."""
        with self._lock:
            g = self._goals.pop(goal_id, None)
            if g is not None and g.done():
                self._ended[goal_id] = g
                while len(self._ended) > 64:
                    self._ended.popitem(last=False)

    def _timeout_error(self, goal: ClientGoal, timeout: float | None) -> GatewayError:
        p = self.presence
        if p is not None and (not p.alive() or p.epoch != goal.epoch):
            return GatewayLost(
                "lost",
                f"goal {goal.goal_id} on {self.name}: the gateway went away while it ran "
                f"and the {timeout:g} s timeout ran out; its outcome is unknown",
            )
        return Timeout("timeout", f"goal {goal.goal_id} did not end within {timeout:g} s")

    def _on_feedback(self, sample: zenoh.Sample) -> None:
        body = _bytes(sample.payload)
        fmt = format_of(str(sample.encoding), body)
        try:
            fb = CODEC.decode(body, _RawFeedback, fmt)
            with self._lock:
                h = self._goals.get(fb.goal_id) or self._ended.get(fb.goal_id)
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
                if h is not None and h._result is None and h.status not in TERMINAL:
                    h.status = st.status
