"""Messages of one topic, as zenoh-python's ``Subscriber`` gives them, sync and asyncio.

>>> with robot.subscribe("/feedback/joint") as joints:        # doctest: +SKIP
...     first = joints.recv(timeout=2)          # the oldest message not yet taken
...     maybe = joints.try_recv()               # or None
...     for msg in joints:                      # until closed
...         print(msg.position)

Messages wait in a FIFO of ``keep`` entries (the oldest are dropped when it is full,
like Zenoh's ring channel). Apart from that queue, :meth:`Subscription.latest` is the
newest message and :meth:`Subscription.wait` the next one to arrive (that satisfies a
condition), and a callback, if given, sees every message on Zenoh's thread.
"""

from __future__ import annotations

import collections
import contextlib
import threading
import time
from collections.abc import AsyncIterator, Callable, Generator, Iterator
from typing import Any

from ..transport.errors import GatewayError, Timeout


def _closed() -> GatewayError:
    return GatewayError("closed", "the subscription is closed")


class Subscription:
    """One topic's messages: iterate, ``recv(timeout)``, ``try_recv()``, ``with``."""

    def __init__(self, callback: Callable[[Any], None] | None = None, keep: int = 100) -> None:
        self._callback = callback
        self._cond = threading.Condition()
        self._fifo: collections.deque[Any] = collections.deque(maxlen=keep)
        self._latest: Any = None
        self.count = 0
        self.received_at = 0.0  # time.monotonic() of the newest message
        self.sub: Any = None
        self._closed = False
        self._undeclare: Callable[[], None] | None = None

    def _on(self, msg: Any) -> None:
        with self._cond:
            if self._closed:  # Zenoh's thread may still deliver one after the undeclare
                return
            self._fifo.append(msg)
            self._latest = msg
            self.count += 1
            self.received_at = time.monotonic()
            self._cond.notify_all()
        if self._callback is not None:
            self._callback(msg)

    @property
    def closed(self) -> bool:
        return self._closed

    def latest(self) -> Any | None:
        """The newest message (None before the first)."""
        with self._cond:
            return self._latest

    def recv(self, timeout: float | None = None) -> Any:
        """Take the oldest queued message, waiting up to ``timeout`` s (None: for ever);
        Timeout when none came, GatewayError("closed") once closed and empty."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while not self._fifo:
                if self._closed:
                    raise _closed()
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    raise Timeout("timeout", f"no message within {timeout:g} s")
                self._cond.wait(left)
            return self._fifo.popleft()

    def try_recv(self) -> Any | None:
        """Take the oldest queued message, or None at once if there is none."""
        with self._cond:
            return self._fifo.popleft() if self._fifo else None

    def wait(self, timeout: float = 5.0, where: Callable[[Any], bool] | None = None) -> Any:
        """The next message that arrives from now on (and satisfies ``where``); Timeout."""
        deadline = time.monotonic() + timeout
        with self._cond:
            seen = self.count
            while True:
                new = self.count - seen
                if new:
                    for msg in list(self._fifo)[-min(new, len(self._fifo)) :] or [self._latest]:
                        if where is None or where(msg):
                            return msg
                    seen = self.count
                if self._closed:
                    raise _closed()
                left = deadline - time.monotonic()
                if left <= 0:
                    raise Timeout("timeout", f"no message within {timeout:g} s")
                self._cond.wait(left)

    def __iter__(self) -> Iterator[Any]:
        while True:
            try:
                yield self.recv()
            except GatewayError as e:
                if e.code == "closed":
                    return
                raise

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Undeclare; waiting readers wake up (iteration ends)."""
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._cond.notify_all()
        if self._undeclare is not None:
            self._undeclare()
        elif self.sub is not None:
            with contextlib.suppress(Exception):  # the session is already closed
                self.sub.undeclare()
        self.sub = None


class AsyncSubscription:
    """The asyncio face of :class:`Subscription`: ``async for``, ``await recv(timeout)``,
    ``try_recv()``, ``async with``. Messages are handed to the event loop as they come."""

    def __init__(self, keep: int = 100) -> None:
        import asyncio

        self._loop = asyncio.get_running_loop()
        self._queue: asyncio.Queue[Any] = asyncio.Queue(keep)
        self._changed = asyncio.Event()
        self.sync = Subscription(self._on_thread, keep=1)

    def _on_thread(self, msg: Any) -> None:
        with contextlib.suppress(RuntimeError):  # the loop is closed: nobody listens
            self._loop.call_soon_threadsafe(self._put, msg)

    def _put(self, msg: Any) -> None:
        if self._queue.full():
            self._queue.get_nowait()
        self._queue.put_nowait(msg)
        self._changed.set()

    @property
    def count(self) -> int:
        return self.sync.count

    @property
    def closed(self) -> bool:
        return self.sync.closed

    def latest(self) -> Any | None:
        return self.sync.latest()

    async def recv(self, timeout: float | None = None) -> Any:
        """Take the oldest queued message, waiting up to ``timeout`` s; Timeout."""
        import asyncio

        while self._queue.empty():
            if self.sync.closed:
                raise _closed()
            self._changed.clear()
            try:
                await asyncio.wait_for(self._changed.wait(), timeout)
            except TimeoutError:
                raise Timeout("timeout", f"no message within {timeout:g} s") from None
        return self._queue.get_nowait()

    def try_recv(self) -> Any | None:
        return None if self._queue.empty() else self._queue.get_nowait()

    async def wait(self, timeout: float = 5.0, where: Callable[[Any], bool] | None = None) -> Any:
        """The next message that arrives from now on (and satisfies ``where``); Timeout."""
        deadline = time.monotonic() + timeout
        while not self._queue.empty():  # only what arrives from now on counts
            self._queue.get_nowait()
        while True:
            msg = await self.recv(max(0.0, deadline - time.monotonic()))
            if where is None or where(msg):
                return msg

    def __aiter__(self) -> AsyncIterator[Any]:
        return self._iter()

    async def _iter(self) -> AsyncIterator[Any]:
        while True:
            try:
                yield await self.recv()
            except GatewayError as e:
                if e.code == "closed":
                    return
                raise

    def __await__(self) -> Generator[Any, None, AsyncSubscription]:
        """``await robot.subscribe(name)`` is the subscription itself (it is declared
        when made), so that code written either way works."""
        return self._self().__await__()

    async def _self(self) -> AsyncSubscription:
        return self

    async def __aenter__(self) -> AsyncSubscription:
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.sync.close()
        self._changed.set()
