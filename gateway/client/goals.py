"""Goal handles: what :meth:`Robot.send_goal` returns, sync and asyncio.

A handle follows the goal's status and feedback and can ``done()``, ``wait(timeout)``,
``result(timeout)`` and ``cancel()``. It is a context manager: leaving the block cancels
the goal if it still runs. Cancelling works as people expect: Ctrl-C
(KeyboardInterrupt) while a sync handle waits, or cancelling the asyncio task that
awaits an async one, cancels the goal on the robot before the interrupt goes on.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable, Generator
from typing import Any, TypeVar

from schemas import TERMINAL, CancelGoalResponse, GetResultResponse

from ..transport import ClientGoal
from ..transport.errors import GatewayError

log = logging.getLogger("robot_gateway.client")

#: How long a cancel sent on the way out (Ctrl-C, task cancelled, ``with`` left) may take.
CANCEL_TIMEOUT_S = 2.0

T = TypeVar("T")


async def sent(send: Callable[[], T], goal_of: Callable[[T], Goal]) -> T:
    """``send()`` (which sends a goal and returns once it is accepted) in a thread.

    If the awaiting task is cancelled before the goal is accepted, the goal that the
    thread is still sending would run on with nobody to cancel it: it is cancelled as
    soon as it is known, then the cancellation goes on."""
    import asyncio

    started = asyncio.ensure_future(asyncio.to_thread(send))
    try:
        return await asyncio.shield(started)
    except asyncio.CancelledError:
        with contextlib.suppress(Exception):  # refused or unreachable: nothing runs
            await asyncio.to_thread(goal_of(await started)._cancel_quietly)
        raise


class Goal:
    """A goal on the robot (see the module)."""

    def __init__(self, inner: ClientGoal) -> None:
        self.inner = inner

    def __repr__(self) -> str:
        return f"<Goal {self.goal_id} on {self.inner.client.name} status {self.status}>"

    @property
    def goal_id(self) -> str:
        return self.inner.goal_id

    @property
    def status(self) -> int:
        """The latest GoalStatus (``schemas.STATUS_*``) the gateway reported."""
        return self.inner.status

    @property
    def feedback(self) -> list[Any]:
        """Every feedback message received so far."""
        return self.inner.feedback

    def done(self) -> bool:
        return self.inner.done()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` s (None: for ever) for the goal to end; True if it did."""
        try:
            return self.inner.wait(timeout)
        except KeyboardInterrupt:
            self._cancel_quietly()
            raise

    def result(self, timeout: float | None = None) -> GetResultResponse:
        """``{status, result}`` once the goal ends. Timeout if it still runs at
        ``timeout``; GatewayLost if the gateway went away meanwhile; GoalUnknown if it
        came back without the goal. Ctrl-C while waiting cancels the goal."""
        try:
            return self.inner.result(timeout)
        except KeyboardInterrupt:
            self._cancel_quietly()
            raise

    def cancel(self, timeout: float = 5.0) -> CancelGoalResponse:
        """Ask the robot to cancel the goal (the status then goes CANCELING, CANCELED)."""
        return self.inner.cancel(timeout)

    def _cancel_quietly(self) -> None:
        """Cancel if it still runs, ignoring a gateway that cannot be reached."""
        if self.inner.done() or self.inner.status in TERMINAL:
            return
        try:
            self.inner.cancel(CANCEL_TIMEOUT_S)
        except GatewayError as e:
            log.warning("could not cancel goal %s: %s", self.goal_id, e.message)

    def __enter__(self) -> Goal:
        return self

    def __exit__(self, *exc: object) -> None:
        self._cancel_quietly()


class AsyncGoal:
    """The asyncio face of :class:`Goal`; awaiting it is awaiting its result."""

    def __init__(self, goal: Goal) -> None:
        import asyncio

        self.sync = goal
        loop = asyncio.get_running_loop()
        self._ended: asyncio.Future[None] = loop.create_future()

        def settle() -> None:
            if not self._ended.done():
                self._ended.set_result(None)

        def on_done(_: ClientGoal) -> None:
            with contextlib.suppress(RuntimeError):  # the loop is gone
                loop.call_soon_threadsafe(settle)

        goal.inner.add_done_callback(on_done)

    def __repr__(self) -> str:
        return f"<AsyncGoal {self.goal_id} status {self.status}>"

    @property
    def goal_id(self) -> str:
        return self.sync.goal_id

    @property
    def status(self) -> int:
        return self.sync.status

    @property
    def feedback(self) -> list[Any]:
        return self.sync.feedback

    def done(self) -> bool:
        return self.sync.done()

    async def wait(self, timeout: float | None = None) -> bool:
        import asyncio

        try:
            await asyncio.wait_for(asyncio.shield(self._ended), timeout)
        except TimeoutError:
            return False
        except asyncio.CancelledError:
            await self._cancel_on_the_way_out()
            raise
        return True

    async def result(self, timeout: float | None = None) -> GetResultResponse:
        """As :meth:`Goal.result`; cancelling the awaiting task cancels the goal."""
        if not await self.wait(timeout):
            raise self.sync.inner.client._timeout_error(self.sync.inner, timeout)
        return self.sync.inner.result(None)  # it has ended: this does not block

    async def cancel(self, timeout: float = 5.0) -> CancelGoalResponse:
        import asyncio

        return await asyncio.to_thread(self.sync.cancel, timeout)

    async def _cancel_on_the_way_out(self) -> None:
        # The task is being cancelled: this await still runs, once.
        import asyncio

        await asyncio.shield(asyncio.to_thread(self.sync._cancel_quietly))

    def __await__(self) -> Generator[Any, None, GetResultResponse]:
        return self.result().__await__()

    async def __aenter__(self) -> AsyncGoal:
        return self

    async def __aexit__(self, *exc: object) -> None:
        import asyncio

        await asyncio.to_thread(self.sync._cancel_quietly)
