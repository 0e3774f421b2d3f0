"""The client's one health policy: how it connects, watches the gateway and comes back.

* **First connect fails fast.** A refused connection raises GatewayNotFound at once
  (Zenoh's client mode does not wait); a gateway that accepts the connection has
  ``timeout`` seconds to answer ``_gateway/info``. ``wait`` > 0 keeps trying a refused
  connection that long (for a gateway that is still starting).
* **Contract.** The gateway's ``contract_version`` must have this client's major number,
  otherwise ContractMismatch (a minor difference only adds fields).
* **Watching.** After that the client follows the gateway's liveliness token
  ``_gateway/alive``: :attr:`Connection.state` is CONNECTED or LOST (or CLOSED).
* **Coming back** (``reconnect=True``, the default). Zenoh reconnects the session
  (retry every 0.2 s growing to 1 s); when the token is back the client asks
  ``_gateway/info`` again, checks the contract, re-declares what depends on the served
  names and goes on. ``reconnect=False`` ends everything with GatewayLost instead.
* **Calls.** A call made while the gateway is away waits for it up to its own timeout;
  a call in flight when it goes away raises GatewayLost when its timeout runs out (or as
  soon as the gateway is back, its outcome being unknown); nothing retries in a loop.
  A goal that ran across a restart ends with GoalUnknown ("unknown_after_restart").
"""

from __future__ import annotations

import enum
import logging
import re
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import zenoh

from schemas import CONTRACT_VERSION, GatewayInfo

from ..transport import Format, Node
from ..transport.config import make_config
from ..transport.errors import (
    ContractMismatch,
    GatewayError,
    GatewayLost,
    GatewayNotFound,
    PayloadError,
    ServiceError,
    Timeout,
)
from ..transport.keys import gateway_key

log = logging.getLogger("robot_gateway.client")


class ConnectionState(enum.Enum):
    """Where the client stands with its gateway."""

    CONNECTED = "connected"
    #: The gateway went away; with ``reconnect`` the client waits for it to come back.
    LOST = "lost"
    #: Closed by the user, or lost for good (``reconnect=False``, contract mismatch).
    CLOSED = "closed"


def open_node(
    endpoints: Sequence[str],
    namespace: str,
    encoding: Format,
    config_file: str | None,
    wait: float,
) -> Node:
    """A client session to ``endpoints``; a refused connection fails at once unless
    ``wait`` seconds are given to keep trying."""
    where = ", ".join(endpoints)
    deadline = time.monotonic() + wait
    while True:
        conf = make_config("client", (), endpoints, config_file)
        if not config_file or "retry" not in Path(config_file).read_text(encoding="utf-8"):
            # Come back quickly after a gateway restart (Zenoh's default starts at 1 s).
            conf.insert_json5(
                "connect/retry",
                '{"period_init_ms": 200, "period_max_ms": 1000, "period_increase_factor": 2}',
            )
        try:
            return Node(zenoh.open(conf), namespace, encoding)
        except zenoh.ZError as e:
            if time.monotonic() >= deadline:
                raise GatewayNotFound(
                    "not_found",
                    f"cannot reach {where} ({_plain(e)}); is `rgw sim` (or `rgw serve`) "
                    "running there?",
                ) from None
            time.sleep(0.05)


def _plain(e: zenoh.ZError) -> str:
    """Zenoh's message without the Rust source location it ends with ("... at
    /root/.cargo/.../orchestrator.rs:447."), which tells a user nothing."""
    text = re.sub(r"\s+at \S+\.rs:\d+\.?\s*$", "", str(e)).strip()
    return re.sub(r"Single\(([^)]*)\)", r"\1", text).rstrip("!. ") or "refused"


def query_info(node: Node, timeout: float) -> GatewayInfo:
    """``_gateway/info``, asked until answered or ``timeout`` (Timeout)."""
    deadline = time.monotonic() + timeout
    key = gateway_key("info", node.namespace)
    while True:
        left = deadline - time.monotonic()
        try:
            return node.query(key, GatewayInfo, None, max(0.05, min(1.0, left)))
        except (Timeout, ServiceError, PayloadError):
            if left <= 0:
                raise Timeout("timeout", f"no answer on {key} within {timeout:g} s") from None
            time.sleep(min(0.05, max(left, 0)))


def check_contract(info: GatewayInfo) -> None:
    ours, theirs = CONTRACT_VERSION.split(".")[0], info.contract_version.split(".")[0]
    if ours != theirs:
        raise ContractMismatch(
            "contract_mismatch",
            f"the gateway speaks contract {info.contract_version}, this client "
            f"{CONTRACT_VERSION}: major versions differ, so messages may mean other things; "
            "use a client of the gateway's version",
            "contract_version",
        )


class Connection:
    """The gateway's presence as this client sees it (see the module's policy)."""

    def __init__(self, node: Node, info: GatewayInfo, reconnect: bool = True) -> None:
        self.node = node
        self.info = info
        self.reconnect = reconnect
        #: Why the connection ended for good (CLOSED), if it did not end by close().
        self.error: GatewayError | None = None
        self._state = ConnectionState.CONNECTED
        self._epoch = 0
        self._cond = threading.Condition()
        self._on_back: list[Callable[[GatewayInfo], None]] = []
        self._on_end: list[Callable[[GatewayError], None]] = []
        self._backoff = 0.05
        self._token = node._keep(
            node.session.liveliness().declare_subscriber(
                gateway_key("alive", node.namespace), self._on_alive, history=True
            )
        )

    # --- what the rest of the client reads ---------------------------------------------

    @property
    def state(self) -> ConnectionState:
        return self._state

    @property
    def epoch(self) -> int:
        """How many times the gateway went away since connect."""
        return self._epoch

    def alive(self) -> bool:
        return self._state is ConnectionState.CONNECTED

    def on_back(self, fn: Callable[[GatewayInfo], None]) -> None:
        """Run ``fn(new_info)`` each time the gateway is back (before calls resume)."""
        self._on_back.append(fn)

    def on_end(self, fn: Callable[[GatewayError], None]) -> None:
        """Run ``fn(error)`` when the connection ends for good (not on close())."""
        self._on_end.append(fn)

    def wait_connected(self, timeout: float | None) -> None:
        """Return when the gateway is there; GatewayLost after ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while self._state is not ConnectionState.CONNECTED:
                if self._state is ConnectionState.CLOSED:
                    raise self._closed_error()
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    raise GatewayLost(
                        "lost",
                        f"the gateway has been away for the whole {timeout:g} s timeout",
                    )
                self._cond.wait(left)

    def wait_change(self, epoch: int, deadline: float) -> None:
        """Sleep until ``deadline`` or until the gateway came back after ``epoch``."""
        with self._cond:
            while time.monotonic() < deadline and not (
                self._epoch != epoch and self._state is ConnectionState.CONNECTED
            ):
                if self._state is ConnectionState.CLOSED:
                    return
                self._cond.wait(deadline - time.monotonic())

    def check(self) -> None:
        """Raise at once unless connected (for topics, which do not wait)."""
        if self._state is ConnectionState.CLOSED:
            raise self._closed_error()
        if self._state is ConnectionState.LOST:
            raise GatewayLost("lost", "the gateway is away; nothing was sent")

    def close(self) -> None:
        self._set(ConnectionState.CLOSED)

    # --- liveliness -------------------------------------------------------------------

    def _closed_error(self) -> GatewayError:
        return self.error or GatewayLost("closed", "the connection is closed")

    def _set(self, state: ConnectionState, lost: bool = False) -> None:
        with self._cond:
            if lost:
                self._epoch += 1
            self._state = state
            self._cond.notify_all()

    def _on_alive(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            if self._state is not ConnectionState.CONNECTED:
                return
            log.warning("the gateway went away")
            self._set(ConnectionState.LOST, lost=True)
            if not self.reconnect:
                self._end(GatewayLost("lost", "the gateway went away (reconnect=False)"))
        elif self._state is ConnectionState.LOST:
            self._backoff = 0.05
            self.node.scheduler.call_later(0.0, self._rejoin)

    def _rejoin(self) -> None:
        if self._state is not ConnectionState.LOST:
            return
        try:
            info = query_info(self.node, 1.0)
            check_contract(info)
        except Timeout:
            self._backoff = min(2 * self._backoff, 1.0)
            self.node.scheduler.call_later(self._backoff, self._rejoin)
            return
        except ContractMismatch as e:
            self._end(e)
            return
        self.info = info
        for fn in self._on_back:
            try:
                fn(info)
            except Exception:
                log.exception("re-declaring after reconnect failed")
        log.warning("the gateway is back")
        self._set(ConnectionState.CONNECTED)

    def _end(self, error: GatewayError) -> None:
        self.error = error
        self._set(ConnectionState.CLOSED)
        for fn in self._on_end:
            try:
                fn(error)
            except Exception:
                log.exception("ending after a lost gateway failed")
