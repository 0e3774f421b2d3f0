"""The Python client SDK.

>>> from gateway.client import connect                      # doctest: +SKIP
>>> with connect("tcp/127.0.0.1:7447") as robot:
...     joints = robot.subscribe("/feedback/joint")
...     print(joints.wait(timeout=2).position)
...     robot.call("/control/set_property", {"property_type": "SpeedRatio", "value": "0.5"})
...     goal = robot.send_goal("/control/move_robot",
...                            {"type": "MoveJoint", "motion_group": "Torso",
...                             "target": [0.0, 0.2, -0.2]}, on_feedback=print)
...     print(goal.result(timeout=30))

Names may be given plain (``/feedback/joint``) or as sim twins (``/feedback/joint_sim``):
the client maps them to what the gateway serves, so one script runs unchanged against
the simulator and the robot. Messages may be Structs or plain dicts; either is checked
against the catalog type before it is sent. For asyncio, :func:`connect_async` gives the
same methods as coroutines and subscriptions as async iterators.
"""

from __future__ import annotations

import asyncio
import collections
import threading
import time
from collections.abc import AsyncIterator, Callable, Sequence
from typing import Any

import msgspec
import zenoh

from schemas import (
    ACTIONS,
    BY_NAME,
    SERVICES,
    Endpoint,
    Event,
    GatewayInfo,
    GetResultResponse,
    message_type,
)

from .transport import (
    DEFAULT_ENDPOINT,
    ActionClient,
    ClientGoal,
    Format,
    Node,
    PayloadError,
    ServiceError,
)
from .transport.codec import translate
from .transport.keys import gateway_key

__all__ = ["AsyncRobot", "GatewayNotFound", "Robot", "ServiceError", "connect", "connect_async"]


class GatewayNotFound(ConnectionError):
    """No gateway answered ``_gateway/info`` in time."""


class Subscription:
    """Messages of one topic: a callback, the latest message, or waiting for the next."""

    def __init__(self, callback: Callable[[Any], None] | None, keep: int = 100) -> None:
        self._callback = callback
        self._cond = threading.Condition()
        self._buf: collections.deque[Any] = collections.deque(maxlen=keep)
        self.count = 0
        self.sub: Any = None

    def _on(self, msg: Any) -> None:
        with self._cond:
            self._buf.append(msg)
            self.count += 1
            self._cond.notify_all()
        if self._callback is not None:
            self._callback(msg)

    def latest(self) -> Any | None:
        with self._cond:
            return self._buf[-1] if self._buf else None

    def wait(self, timeout: float = 5.0, where: Callable[[Any], bool] | None = None) -> Any:
        """The next message that arrives (and satisfies ``where``), or TimeoutError."""
        deadline = time.monotonic() + timeout
        with self._cond:
            seen = self.count
            while True:
                new = self.count - seen
                if new:
                    for msg in list(self._buf)[-min(new, len(self._buf)) :]:
                        if where is None or where(msg):
                            return msg
                    seen = self.count
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no message within {timeout:g} s")
                self._cond.wait(left)

    def close(self) -> None:
        if self.sub is not None:
            self.sub.undeclare()
            self.sub = None


class Robot:
    """A connection to one gateway (see :func:`connect`)."""

    def __init__(self, node: Node, info: GatewayInfo) -> None:
        self.node = node
        self.info = info
        self._served = {e.plain_name: e.name for e in info.endpoints}
        self._publishers: dict[str, Any] = {}
        self._actions: dict[str, ActionClient] = {}
        self._lock = threading.Lock()

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.node.close()

    def resolve(self, name: str) -> tuple[str, Endpoint]:
        """The served name and catalog entry for a plain or twin name."""
        e = BY_NAME.get(name)
        if e is None:
            raise KeyError(f"{name} is not an endpoint of the interface (see `rgw list`)")
        if name in e.aliases:
            return name, e
        return self._served.get(e.name, e.served_name(self.info.names)), e  # type: ignore[arg-type]

    @staticmethod
    def _as(type_: type[Any], msg: Any) -> Any:
        """``msg`` as ``type_``, checked; a PayloadError (a ValueError) names the field."""
        if isinstance(msg, type_):
            return msg
        try:
            return msgspec.convert(msg, type_)
        except msgspec.ValidationError as e:
            raise translate(e, type_) from e

    def subscribe(
        self, name: str, callback: Callable[[Any], None] | None = None, keep: int = 100
    ) -> Subscription:
        served, e = self.resolve(name)
        if e.kind != "pub":
            raise ValueError(f"{name} is a {e.kind}, not a topic the robot publishes")
        s = Subscription(callback, keep)
        s.sub = self.node.subscribe(served, message_type(e), s._on)
        return s

    def next(
        self, name: str, timeout: float = 5.0, where: Callable[[Any], bool] | None = None
    ) -> Any:
        """The next message on a topic (that satisfies ``where``): subscribe, wait, leave."""
        s = self.subscribe(name, keep=10)
        try:
            return s.wait(timeout, where)
        finally:
            s.close()

    def events(self, callback: Callable[[Event], None] | None = None) -> Subscription:
        """Records of ``_gateway/events``: why a topic command was refused."""
        s = Subscription(callback)
        s.sub = self.node.subscribe("_gateway/events", Event, s._on)
        return s

    def publish(self, name: str, msg: Any) -> None:
        """Send a command; it is checked here first, so a bad one raises ValueError."""
        served, e = self.resolve(name)
        if e.kind != "sub":
            raise ValueError(f"{name} is a {e.kind}, not a command topic")
        msg = self._as(message_type(e), msg)
        with self._lock:
            pub = self._publishers.get(served)
            if pub is None:
                pub = self._publishers[served] = self.node.publisher(served, "command")
        pub.put(msg)

    def call(self, name: str, request: Any = None, timeout: float = 10.0) -> Any:
        """Call a service; raises ServiceError (code, message, field) when it refuses."""
        served, e = self.resolve(name)
        if e.kind != "srv":
            raise ValueError(f"{name} is a {e.kind}, not a service")
        srv = SERVICES[e.type]
        req = self._as(srv.Request, request if request is not None else {})
        return self.node.call(served, srv, req, timeout)

    def send_goal(
        self,
        name: str,
        goal: Any,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float = 10.0,
    ) -> ClientGoal:
        """Send an action goal; raises GoalRejected with the reason when refused."""
        served, e = self.resolve(name)
        if e.kind != "act":
            raise ValueError(f"{name} is a {e.kind}, not an action")
        act = ACTIONS[e.type]
        with self._lock:
            client = self._actions.get(served)
            if client is None:
                client = self._actions[served] = ActionClient(self.node, served, act)
        return client.send_goal(self._as(act.Goal, goal), on_feedback, timeout)

    def action(
        self,
        name: str,
        goal: Any,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float | None = None,
    ) -> GetResultResponse:
        """Send a goal and wait for its result."""
        return self.send_goal(name, goal, on_feedback).result(timeout)


def _wait_info(node: Node, timeout: float, where: str) -> GatewayInfo:
    deadline = time.monotonic() + timeout
    key = gateway_key("info", node.namespace)
    while True:
        left = deadline - time.monotonic()
        try:
            return node.query(key, GatewayInfo, None, max(0.05, min(1.0, left)))
        except (TimeoutError, ServiceError, PayloadError):
            if left <= 0:
                break
            time.sleep(min(0.05, max(left, 0)))
    ns = f" in namespace {node.namespace!r}" if node.namespace else ""
    raise GatewayNotFound(
        f"no robot-gateway answered on {where}{ns} within {timeout:g} s; "
        "is `rgw sim` (or `rgw serve`) running there?"
    )


def connect(
    endpoint: str | Sequence[str] = DEFAULT_ENDPOINT,
    namespace: str = "",
    timeout: float = 10.0,
    encoding: Format = "msgpack",
    config_file: str | None = None,
) -> Robot:
    """Connect to a gateway and wait until it answers ``_gateway/info``.

    ``endpoint`` is a Zenoh locator (or several); ``encoding`` what this client sends.
    Raises GatewayNotFound when nothing answers within ``timeout`` seconds.
    """
    eps = [endpoint] if isinstance(endpoint, str) else list(endpoint)
    where = ", ".join(eps)
    deadline = time.monotonic() + timeout
    while True:  # a client session fails at once while nothing listens yet: retry
        try:
            node = Node.open(
                mode="client",
                connect=eps,
                config_file=config_file,
                namespace=namespace,
                output_format=encoding,
            )
            break
        except zenoh.ZError as e:
            if time.monotonic() >= deadline:
                raise GatewayNotFound(
                    f"cannot reach {where} within {timeout:g} s ({e}); "
                    "is `rgw serve` running there?"
                ) from None
            time.sleep(0.05)
    try:
        info = _wait_info(node, max(0.1, deadline - time.monotonic()), where)
    except BaseException:
        node.close()
        raise
    return Robot(node, info)


class AsyncRobot:
    """The asyncio face of :class:`Robot`: the same methods, awaited."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.info = robot.info

    async def __aenter__(self) -> AsyncRobot:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await asyncio.to_thread(self.robot.close)

    async def call(self, name: str, request: Any = None, timeout: float = 10.0) -> Any:
        return await asyncio.to_thread(self.robot.call, name, request, timeout)

    async def publish(self, name: str, msg: Any) -> None:
        self.robot.publish(name, msg)

    async def action(
        self,
        name: str,
        goal: Any,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float | None = None,
    ) -> GetResultResponse:
        g = await asyncio.to_thread(self.robot.send_goal, name, goal, on_feedback)
        return await asyncio.to_thread(g.result, timeout)

    async def stream(self, name: str, maxsize: int = 100) -> AsyncIterator[Any]:
        """Messages of a topic as they arrive (the oldest are dropped if not consumed)."""
        loop = asyncio.get_running_loop()
        queue: asyncio.Queue[Any] = asyncio.Queue(maxsize)

        def put(msg: Any) -> None:
            if queue.full():
                queue.get_nowait()
            queue.put_nowait(msg)

        def on(msg: Any) -> None:
            loop.call_soon_threadsafe(put, msg)

        sub = self.robot.subscribe(name, on, keep=1)
        try:
            while True:
                yield await queue.get()
        finally:
            sub.close()


async def connect_async(
    endpoint: str | Sequence[str] = DEFAULT_ENDPOINT,
    namespace: str = "",
    timeout: float = 10.0,
    encoding: Format = "msgpack",
) -> AsyncRobot:
    robot = await asyncio.to_thread(connect, endpoint, namespace, timeout, encoding)
    return AsyncRobot(robot)
