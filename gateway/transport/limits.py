"""What the gateway accepts and how loudly it refuses: input sizes, quoted text, log rate.

* **Sizes.** Every input is refused by its length before anything copies or decodes it,
  with a limit per endpoint class (:data:`INPUT_LIMITS`); commands, requests and goals
  are small, so one 100 MB request costs a length check, not a decode that holds the
  GIL while the 1 kHz loop waits. Zenoh's own defragmentation limit on the gateway's
  session is set to match (:data:`ZENOH_MAX_MESSAGE`).
* **Quotes.** A refusal quotes at most a short, escaped prefix of what it refuses
  (``schemas.quote``); :func:`clip` is the last guard on any message or field that
  leaves the gateway.
* **Logs.** :class:`RefusalLog` writes at most a few refusal lines per endpoint and
  period, and then one line with the count of those it suppressed. Events are not
  rate limited: the wire contract promises one per refused command.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Final, Literal

InputClass = Literal["command", "service", "goal", "action", "gateway"]

#: The largest payload accepted per endpoint class, in bytes (docs/wire.md, "Limits").
INPUT_LIMITS: Final[Mapping[InputClass, int]] = MappingProxyType(
    {
        "command": 64 * 1024,  # command topics (a full 20-joint command is < 1 KiB)
        "service": 64 * 1024,  # service requests
        "goal": 64 * 1024,  # action send_goal
        "action": 4 * 1024,  # action cancel_goal and get_result: a goal id
        "gateway": 4 * 1024,  # _gateway/* queries (info takes no payload)
    }
)

#: ``transport/link/rx/max_message_size`` of the gateway's session: the largest class
#: limit, rounded up to a MiB. Zenoh drops a message above it while reassembling it,
#: before Python sees it (a query then times out instead of getting ``too_large``).
#: It bounds what crosses the network only: a local sender's message that fits its
#: shared-memory pool (Zenoh's ``transport_optimization``, 16 MiB by default) arrives as
#: a reference, never reassembled, and is refused by the length check. The SDK refuses
#: anything over :data:`INPUT_LIMITS` before sending it (``query.get``, ``Publisher``).
ZENOH_MAX_MESSAGE: Final = 1024 * 1024

#: How much of a client's text a refusal may carry, and the longest message or field.
MESSAGE_LIMIT: Final = 400
FIELD_LIMIT: Final = 120


def input_class(key: str) -> InputClass:
    """The endpoint class of a queryable's key expression."""
    if key.endswith("/_action/send_goal"):
        return "goal"
    if key.endswith(("/_action/cancel_goal", "/_action/get_result")):
        return "action"
    if key.startswith("_gateway/") or "/_gateway/" in key:
        return "gateway"
    return "service"


def too_large(size: int, klass: InputClass) -> str:
    limit = INPUT_LIMITS[klass]
    what = {"command": "a command", "goal": "a goal", "action": "an action request"}.get(
        klass, "a request"
    )
    return f"payload is {size} bytes; {what} may be at most {limit} bytes"


def clip(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` with control characters escaped, cut to ``limit`` characters."""
    if not text.isprintable():
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text[: limit * 2])
    if len(text) > limit:
        return text[: limit - 1] + "…"
    return text


class RefusalLog:
    """Rate-limited refusal logging, per endpoint.

    At most ``burst`` lines per endpoint in each ``period`` seconds; the refusals beyond
    them are counted, and one line at the end of the period says how many there were.
    """

    def __init__(
        self,
        logger: logging.Logger,
        burst: int = 5,
        period: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._log = logger
        self._burst = burst
        self._period = period
        self._clock = clock
        self._lock = threading.Lock()
        # endpoint -> [window start, lines this window, suppressed this window, timer armed]
        self._state: dict[str, list[float]] = {}
        self._timers: list[threading.Timer] = []
        self._closed = False

    def __call__(self, level: int, endpoint: str, message: str) -> bool:
        """Log ``endpoint: message`` unless the endpoint's budget is spent; True if logged."""
        now = self._clock()
        with self._lock:
            st = self._state.get(endpoint)
            if st is None or now - st[0] >= self._period:
                if st is not None and st[2] and not st[3]:
                    self._summary(endpoint, int(st[2]))
                st = self._state[endpoint] = [now, 0, 0, 0]
            if st[1] < self._burst:
                st[1] += 1
                logged = True
            else:
                st[2] += 1
                logged = False
                if not st[3] and not self._closed:
                    st[3] = 1
                    t = threading.Timer(st[0] + self._period - now, self._flush, (endpoint, st))
                    t.daemon = True
                    self._timers = [x for x in self._timers if x.is_alive()]
                    self._timers.append(t)
                    t.start()
        if logged:
            self._log.log(level, "%s: %s", endpoint, clip(message))
        return logged

    def suppressed(self, endpoint: str) -> int:
        with self._lock:
            st = self._state.get(endpoint)
            return int(st[2]) if st else 0

    def _flush(self, endpoint: str, st: list[float]) -> None:
        with self._lock:
            n = int(st[2])
            st[2] = 0
            if self._state.get(endpoint) is st:
                # The window is over: the next refusal starts a fresh one.
                self._state.pop(endpoint, None)
        if n:
            self._summary(endpoint, n)

    def _summary(self, endpoint: str, n: int) -> None:
        self._log.warning(
            "%s: %d more refusals suppressed in the last %g s", endpoint, n, self._period
        )

    def close(self) -> None:
        with self._lock:
            self._closed = True
            timers, self._timers = self._timers, []
        for t in timers:
            t.cancel()
