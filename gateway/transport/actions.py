"""Actions over Zenoh (WIRE.md): send_goal, cancel_goal, get_result, feedback, status.

Server side, one :class:`ActionServer` per action name; each accepted goal runs
``execute(handle)`` on a thread of its own, so several goals run at once and a goal may
last as long as it needs. ``get_result`` is answered when the goal ends: the query is
held, not polled. Client side, :class:`ActionClient` sends goals, follows feedback and
status, cancels, and waits for the result across as many queries as that takes.

>>> def execute(goal):                           # doctest: +SKIP
...     for i in range(10):
...         if goal.wait_cancel(0.1):
...             return goal.canceled(Result())
...         goal.publish_feedback(Feedback(progress=10 * i))
...     return Result(success=True)
>>> ActionServer(node, "/supervisor/change_system_mode", ChangeSystemMode, execute)
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import msgspec
import zenoh

from schemas import (
    CANCEL_NONE,
    CANCEL_REJECTED,
    CANCEL_TERMINATED,
    CANCEL_UNKNOWN_GOAL,
    STATUS_ABORTED,
    STATUS_ACCEPTED,
    STATUS_CANCELED,
    STATUS_CANCELING,
    STATUS_EXECUTING,
    STATUS_NAMES,
    STATUS_SUCCEEDED,
    TERMINAL,
    ActionType,
    CancelGoalRequest,
    CancelGoalResponse,
    FeedbackMessage,
    GetResultRequest,
    GetResultResponse,
    GoalInfo,
    GoalStatus,
    GoalStatusArray,
    SendGoalRequest,
    SendGoalResponse,
    Time,
)

from .codec import CODEC, Format, PayloadError, format_of
from .keys import action_key
from .node import Node, ServiceError, _bytes, encoding_of

log = logging.getLogger("robot_gateway.actions")

Clock = Callable[[], Time]


class GoalRejected(Exception):
    """Raised by an ``accept`` callback (or seen by a client) when a goal is refused."""


class ServerGoal:
    """An accepted goal on the server: its id, goal, status; feedback and ending."""

    def __init__(self, server: ActionServer, goal_id: str, goal: Any, stamp: Time) -> None:
        self.goal_id = goal_id
        self.goal = goal
        self.stamp = stamp
        self.status = STATUS_ACCEPTED
        self.result: Any = None
        self._server = server
        self._cancel = threading.Event()
        self._done = threading.Event()
        self._waiters: list[tuple[zenoh.Query, Format]] = []
        self._lock = threading.Lock()

    @property
    def cancel_requested(self) -> bool:
        return self._cancel.is_set()

    @property
    def is_active(self) -> bool:
        return self.status not in TERMINAL

    def wait_cancel(self, timeout: float) -> bool:
        """Sleep up to ``timeout`` seconds, waking early if a cancel arrives."""
        return self._cancel.wait(timeout)

    def wait(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)

    def publish_feedback(self, feedback: msgspec.Struct) -> None:
        self._server._feedback(self, feedback)

    def set_executing(self) -> None:
        self._server._set_status(self, STATUS_EXECUTING)

    def succeed(self, result: msgspec.Struct) -> msgspec.Struct:
        self._server._finish(self, STATUS_SUCCEEDED, result)
        return result

    def abort(self, result: msgspec.Struct) -> msgspec.Struct:
        self._server._finish(self, STATUS_ABORTED, result)
        return result

    def canceled(self, result: msgspec.Struct) -> msgspec.Struct:
        self._server._finish(self, STATUS_CANCELED, result)
        return result


class ActionServer:
    """Serve one action on ``node``.

    ``execute(goal)`` runs on its own thread for each accepted goal and ends it by
    calling ``goal.canceled(result)`` (when it honours a cancel request) or
    ``goal.abort(result)``, or by returning a Result, which makes it succeeded; an
    exception aborts the goal. ``accept(goal)``
    may raise GoalRejected (or a PayloadError) to refuse a goal before it starts;
    ``on_cancel(goal)`` may return False to refuse a cancel. Terminal goals are kept for
    ``retain_s`` seconds (at most ``retain`` of them) so late ``get_result`` calls work.
    """

    def __init__(
        self,
        node: Node,
        name: str,
        action: ActionType,
        execute: Callable[[ServerGoal], msgspec.Struct | None],
        accept: Callable[[Any], None] | None = None,
        on_cancel: Callable[[ServerGoal], bool] | None = None,
        clock: Clock = Time.now,
        retain_s: float = 900.0,
        retain: int = 1000,
        key_name: str | None = None,
    ) -> None:
        self.node = node
        self.name = name
        self.action = action
        self._execute = execute
        self._accept = accept
        self._on_cancel = on_cancel
        self._clock = clock
        self._retain_s = retain_s
        self._retain = retain
        self._goals: OrderedDict[str, ServerGoal] = OrderedDict()
        self._ended_at: dict[str, float] = {}
        self._lock = threading.RLock()
        ns = node.namespace
        kn = key_name or name
        self._feedback_pub = node.session.declare_publisher(
            action_key(kn, "feedback", ns), **_pub_qos()
        )
        self._status_pub = node.session.declare_publisher(
            action_key(kn, "status", ns), **_pub_qos()
        )
        node._keep(self._feedback_pub)
        node._keep(self._status_pub)
        node.queryable(action_key(kn, "send_goal", ns), self._on_send_goal)
        node.queryable(action_key(kn, "cancel_goal", ns), self._on_cancel_goal)
        node.queryable(action_key(kn, "get_result", ns), self._on_get_result)
        self._closed = False
        node._keep(self)  # closed before its publishers: cancels what still runs

    # --- queries ----------------------------------------------------------------------

    def _on_send_goal(self, query: zenoh.Query, payload: bytes, fmt: Format) -> None:
        stamp = self._clock()

        def refuse(message: str) -> None:
            self.node.reply(
                query, SendGoalResponse(accepted=False, stamp=stamp, message=message), fmt
            )
            log.info("%s: goal rejected: %s", self.name, message)

        try:
            req = CODEC.decode(payload, SendGoalRequest, fmt)
        except PayloadError as e:
            return refuse(e.message)
        try:
            goal = CODEC.decode(bytes(req.goal), self.action.Goal, fmt)
            if self._accept is not None:
                self._accept(goal)
        except PayloadError as e:
            return refuse(f"goal.{e.message}" if e.field else e.message)
        except GoalRejected as e:
            return refuse(str(e))
        goal_id = req.goal_id or uuid.uuid4().hex
        with self._lock:
            if goal_id in self._goals:
                self.node.reply(
                    query,
                    SendGoalResponse(
                        accepted=False,
                        goal_id=goal_id,
                        stamp=stamp,
                        message=f"goal_id {goal_id} is already in use",
                    ),
                    fmt,
                )
                return
            handle = ServerGoal(self, goal_id, goal, stamp)
            self._goals[goal_id] = handle
            self._prune()
        self.node.reply(query, SendGoalResponse(accepted=True, goal_id=goal_id, stamp=stamp), fmt)
        self._publish_status()
        threading.Thread(
            target=self._run, args=(handle,), daemon=True, name=f"goal-{goal_id[:8]}"
        ).start()

    def _run(self, handle: ServerGoal) -> None:
        if handle.status == STATUS_ACCEPTED:
            self._set_status(handle, STATUS_EXECUTING)
        try:
            result = self._execute(handle)
        except Exception as e:
            log.exception("%s: goal %s failed", self.name, handle.goal_id)
            result = None
            if handle.is_active:
                self._finish(
                    handle,
                    STATUS_ABORTED,
                    _result_with_message(self.action.Result, f"internal error: {e}"),
                )
            return
        if handle.is_active:
            if result is None:
                result = self.action.Result()
            self._finish(handle, STATUS_SUCCEEDED, result)

    def _on_cancel_goal(self, query: zenoh.Query, payload: bytes, fmt: Format) -> None:
        try:
            req = CODEC.decode(payload, CancelGoalRequest, fmt)
        except PayloadError as e:
            self.node.reply_err(query, e.code, e.message, e.field, fmt)
            return
        with self._lock:
            if req.goal_id:
                h = self._goals.get(req.goal_id)
                if h is None:
                    self.node.reply(query, CancelGoalResponse(return_code=CANCEL_UNKNOWN_GOAL), fmt)
                    return
                if not h.is_active:
                    self.node.reply(query, CancelGoalResponse(return_code=CANCEL_TERMINATED), fmt)
                    return
                targets = [h]
            else:
                targets = [h for h in self._goals.values() if h.is_active]
        canceling = []
        for h in targets:
            if self._on_cancel is not None and not self._on_cancel(h):
                continue
            h._cancel.set()
            if h.is_active:
                self._set_status(h, STATUS_CANCELING)
            canceling.append(GoalInfo(goal_id=h.goal_id, stamp=h.stamp))
        code = CANCEL_NONE if canceling or not targets else CANCEL_REJECTED
        self.node.reply(query, CancelGoalResponse(return_code=code, goals_canceling=canceling), fmt)

    def _on_get_result(self, query: zenoh.Query, payload: bytes, fmt: Format) -> None:
        try:
            req = CODEC.decode(payload, GetResultRequest, fmt)
        except PayloadError as e:
            self.node.reply_err(query, e.code, e.message, e.field, fmt)
            return
        with self._lock:
            h = self._goals.get(req.goal_id)
            if h is None:
                self.node.reply_err(
                    query,
                    "unknown_goal",
                    f"goal_id: no goal {req.goal_id} on {self.name}",
                    "goal_id",
                    fmt,
                )
                return
            with h._lock:
                if h.is_active:
                    h._waiters.append((query, fmt))  # answered by _finish
                    return
        self.node.reply(query, GetResultResponse(status=h.status, result=h.result), fmt)

    # --- goal life --------------------------------------------------------------------

    def _feedback(self, h: ServerGoal, feedback: msgspec.Struct) -> None:
        if self._closed:
            return
        fmt = self.node.output_format
        self._put(
            self._feedback_pub,
            CODEC.encode(FeedbackMessage(goal_id=h.goal_id, feedback=feedback), fmt),
            fmt,
        )

    def _put(self, pub: zenoh.Publisher, payload: bytes, fmt: Format) -> None:
        try:
            pub.put(payload, encoding=encoding_of(fmt))
        except zenoh.ZError:
            if not self._closed:  # closing races with a goal's last words: drop them
                raise

    def _set_status(self, h: ServerGoal, status: int) -> None:
        with h._lock:
            if not h.is_active:
                return
            h.status = status
        self._publish_status()

    def _finish(self, h: ServerGoal, status: int, result: msgspec.Struct) -> None:
        with h._lock:
            if not h.is_active:
                return
            h.status, h.result = status, result
            waiters, h._waiters = h._waiters, []
        with self._lock:
            self._ended_at[h.goal_id] = time.monotonic()
        h._done.set()
        log.info("%s: goal %s %s", self.name, h.goal_id, STATUS_NAMES[status])
        for query, fmt in waiters:
            try:
                self.node.reply(query, GetResultResponse(status=status, result=result), fmt)
            except Exception:  # the caller gave up waiting
                log.debug("late result for %s not delivered", h.goal_id)
        self._publish_status()

    def _prune(self) -> None:
        now = time.monotonic()
        ended = [g for g, t in self._ended_at.items() if now - t > self._retain_s]
        while len(self._ended_at) - len(ended) > self._retain:
            oldest = min(
                (g for g in self._ended_at if g not in ended), key=self._ended_at.__getitem__
            )
            ended.append(oldest)
        for g in ended:
            self._ended_at.pop(g, None)
            self._goals.pop(g, None)

    def _publish_status(self) -> None:
        with self._lock:
            if self._closed:
                return
            lst = [
                GoalStatus(goal_id=h.goal_id, stamp=h.stamp, status=h.status)
                for h in self._goals.values()
            ]
        fmt = self.node.output_format
        self._put(self._status_pub, CODEC.encode(GoalStatusArray(status_list=lst), fmt), fmt)

    def close(self) -> None:
        """Ask every running goal to stop; nothing is published from here on."""
        self._closed = True
        for h in self.goals():
            h._cancel.set()

    def goals(self) -> list[ServerGoal]:
        with self._lock:
            return list(self._goals.values())


def _pub_qos() -> dict[str, Any]:
    return dict(
        priority=zenoh.Priority.INTERACTIVE_HIGH,
        express=True,
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
    )


def _result_with_message(result_type: type[msgspec.Struct], message: str) -> msgspec.Struct:
    fields = msgspec.structs.fields(result_type)
    if any(f.name == "message" for f in fields):
        return result_type(message=message)
    return result_type()


# --- client -------------------------------------------------------------------------------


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
