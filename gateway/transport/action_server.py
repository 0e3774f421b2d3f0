"""Actions over Zenoh (docs/wire.md), server side: send_goal, cancel_goal, get_result,
feedback, status.

One :class:`ActionServer` per action name; each accepted goal runs ``execute(handle)``
on a worker of the action's pool, so several goals run at once and a goal may last as
long as it needs. At most ``max_active`` goals are in flight per action (beyond, a goal
is refused with the reason), so the pool never grows past that: no thread per goal.
``get_result`` is answered when the goal ends: the query is held, not polled. The
status list carries the goals in flight and those that ended in the last ``linger_s``
seconds (results stay for ``get_result`` much longer), so it does not grow with history.
An ended goal is kept as a small record (its status, result and stamp), not as the
:class:`ServerGoal` that ran it with its events and locks: the soak's 1,000 retained
goals held 4 MB that way (issue 9).

A goal is refused before ``accept`` is called for anything the server can tell by
itself (a malformed request, a goal_id in use, the cap): ``accept`` may take the goal's
place in a queue, so it is the last check, and a refusal never holds a place.
The client side is :mod:`.action_client`.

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
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import msgspec
import zenoh

from schemas import (
    CANCEL_NONE,
    CANCEL_REJECTED,
    CANCEL_TERMINATED,
    CANCEL_UNKNOWN_GOAL,
    STATUS_ABORTED,
    STATUS_ACCEPTED,
    STATUS_CANCELING,
    STATUS_EXECUTING,
    STATUS_NAMES,
    STATUS_SUCCEEDED,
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

from .codec import CODEC, Format, PayloadError
from .errors import GoalRejected
from .keys import action_key
from .node import Node, encoding_of
from .server_goal import ServerGoal

log = logging.getLogger("robot_gateway.actions")

Clock = Callable[[], Time]

#: At most this many ended goals stay on the status list (for ``linger_s`` at most).
LINGER_MAX = 8


class Ended(NamedTuple):
    """What is kept of a goal that ended, for ``get_result`` and the status list."""

    at: float  # time.monotonic() when it ended
    status: int
    result: msgspec.Struct
    stamp: Time


class ActionServer:
    """Serve one action on ``node``.

    ``execute(goal)`` runs on its own thread for each accepted goal and ends it by
    calling ``goal.canceled(result)`` (when it honours a cancel request) or
    ``goal.abort(result)``, or by returning a Result, which makes it succeeded; an
    exception aborts the goal. ``accept(goal)``
    may raise GoalRejected (or a PayloadError) to refuse a goal before it starts;
    ``on_cancel(goal)`` may return False to refuse a cancel. Terminal goals are kept for
    ``retain_s`` seconds (at most ``retain`` of them) so late ``get_result`` calls work,
    and listed on the status topic for ``linger_s`` seconds after they end.
    ``max_active`` caps the goals in flight (and the workers that run them).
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
        max_active: int = 32,
        linger_s: float = 1.0,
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
        self._goals: dict[str, ServerGoal] = {}  # in flight
        self._ended: OrderedDict[str, Ended] = OrderedDict()  # oldest first
        self._lock = threading.RLock()
        self._max_active = max_active
        self._linger_s = linger_s
        self._active = 0  # goals admitted whose execute has not returned
        self._pending: set[str] = set()  # goal ids being accepted right now
        self._pool = ThreadPoolExecutor(max_workers=max_active, thread_name_prefix="rgw-goal")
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

        goal_id_sent = ""

        def refuse(message: str, code: str, field: str = "") -> None:
            # the goal_id the client sent and the code of reply_err (contract 1.4)
            self.node.reply(
                query,
                SendGoalResponse(
                    accepted=False,
                    goal_id=goal_id_sent,
                    stamp=stamp,
                    message=message,
                    code=code,
                    field=field,
                ),
                fmt,
            )
            log.info("%s: goal rejected: %s", self.name, message)

        try:
            req = CODEC.decode(payload, SendGoalRequest, fmt)
        except PayloadError as e:
            return refuse(e.message, e.code, e.field)
        goal_id_sent = req.goal_id
        try:
            goal = CODEC.decode(bytes(req.goal), self.action.Goal, fmt)
        except PayloadError as e:
            if e.field:
                return refuse(f"goal.{e.message}", e.code, f"goal.{e.field}")
            return refuse(e.message, e.code)
        goal_id = req.goal_id or uuid.uuid4().hex
        with self._lock:  # what the server can tell by itself comes before accept
            if goal_id in self._goals or goal_id in self._ended or goal_id in self._pending:
                self.node.reply(
                    query,
                    SendGoalResponse(
                        accepted=False,
                        goal_id=goal_id,
                        stamp=stamp,
                        message=f"goal_id {goal_id} is already in use",
                        code="duplicate",
                        field="goal_id",
                    ),
                    fmt,
                )
                return
            if self._active + len(self._pending) >= self._max_active:
                return refuse(
                    f"{self.name}: {self._max_active} goals in flight, the most it takes; "
                    "wait for one to end",
                    "busy",
                )
            self._pending.add(goal_id)
        try:
            if self._accept is not None:
                self._accept(goal)  # the last check: it may take the goal's place in line
        except (PayloadError, GoalRejected) as e:
            self._unpend(goal_id)
            if isinstance(e, PayloadError) and e.field:
                return refuse(f"goal.{e.message}", e.code, f"goal.{e.field}")
            return refuse(e.message, e.code, e.field)
        except BaseException:
            self._unpend(goal_id)
            raise
        with self._lock:
            self._pending.discard(goal_id)
            handle = ServerGoal(self, goal_id, goal, stamp)
            self._goals[goal_id] = handle
            self._active += 1
            self._prune()
        try:
            self.node.reply(
                query, SendGoalResponse(accepted=True, goal_id=goal_id, stamp=stamp), fmt
            )
        finally:  # accepted: it runs, even if the reply could not go out
            self._publish_status()
            self._pool.submit(self._run, handle)

    def _unpend(self, goal_id: str) -> None:
        with self._lock:
            self._pending.discard(goal_id)

    def _run(self, handle: ServerGoal) -> None:
        try:
            self._run_one(handle)
        finally:
            with self._lock:
                self._active -= 1

    def _run_one(self, handle: ServerGoal) -> None:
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
            # ruling 22: a result with success = false ends ABORTED, never SUCCEEDED
            ok = getattr(result, "success", True) is not False
            self._finish(handle, STATUS_SUCCEEDED if ok else STATUS_ABORTED, result)

    def _on_cancel_goal(self, query: zenoh.Query, payload: bytes, fmt: Format) -> None:
        try:
            req = CODEC.decode(payload, CancelGoalRequest, fmt)
        except PayloadError as e:
            self.node.reply_err(query, e.code, e.message, e.field, fmt)
            return
        with self._lock:
            if req.goal_id:
                h = self._goals.get(req.goal_id)
                if h is None and req.goal_id not in self._ended:
                    self.node.reply(query, CancelGoalResponse(return_code=CANCEL_UNKNOWN_GOAL), fmt)
                    return
                if h is None or not h.is_active:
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
            ended = self._ended.get(req.goal_id)
            if ended is not None:
                status, result = ended.status, ended.result
            elif h is None:
                self.node.reply_err(
                    query,
                    "unknown_goal",
                    f"goal_id: no goal {req.goal_id} on {self.name}",
                    "goal_id",
                    fmt,
                )
                return
            else:
                with h._lock:
                    if h.is_active:
                        h._waiters.append((query, fmt))  # answered by _finish
                        return
                    status, result = h.status, h.result  # ending right now
        self.node.reply(query, GetResultResponse(status=status, result=result), fmt)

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
        with self._lock:  # from here on only this record is kept of it
            self._ended[h.goal_id] = Ended(time.monotonic(), status, result, h.stamp)
            self._goals.pop(h.goal_id, None)
            self._prune()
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
        while self._ended:
            oldest = next(iter(self._ended.values()))
            if len(self._ended) <= self._retain and now - oldest.at <= self._retain_s:
                break
            self._ended.popitem(last=False)

    def _publish_status(self) -> None:
        with self._lock:
            if self._closed:
                return
            now = time.monotonic()
            recent: list[GoalStatus] = []  # among the last few to end: the others retire
            for g in reversed(self._ended):
                e = self._ended[g]
                if len(recent) == LINGER_MAX or now - e.at > self._linger_s:
                    break
                recent.append(GoalStatus(goal_id=g, stamp=e.stamp, status=e.status))
            lst = [  # in flight, then the recent ones in the order they were accepted
                GoalStatus(goal_id=h.goal_id, stamp=h.stamp, status=h.status)
                for h in self._goals.values()
                if h.is_active
            ]
            lst += sorted(recent, key=lambda st: (st.stamp.sec, st.stamp.nanosec))
        fmt = self.node.output_format
        self._put(self._status_pub, CODEC.encode(GoalStatusArray(status_list=lst), fmt), fmt)

    def close(self) -> None:
        """Ask every running goal to stop; nothing is published from here on."""
        self._closed = True
        for h in self.goals():
            h._cancel.set()
        self._pool.shutdown(wait=False)

    def goals(self) -> list[ServerGoal]:
        """The goals in flight (those that ended are kept only as records)."""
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
