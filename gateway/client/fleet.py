"""The robots on a Zenoh network: who is there (:func:`discover`) and who comes and goes
(:class:`Fleet`).

Nothing new on the wire: every gateway already holds the liveliness token
``<ns>/_gateway/alive`` while it runs and answers ``<ns>/_gateway/info`` (docs/wire.md).
One liveliness query and one wildcard query, ``**/_gateway/info``, through whatever
router or peer the locator names, list them all, each reply on its own namespace's key;
a liveliness subscriber sees a gateway leave as soon as Zenoh does (its session closed,
its process died: its link dropped at once; a silent link: Zenoh's lease, 10 s by
default).

>>> from gateway.client import connect, discover                    # doctest: +SKIP
>>> for r in discover("tcp/127.0.0.1:7447", timeout=2):
...     print(r.namespace, r.info.backend, r.info.system_mode)
...     with connect("tcp/127.0.0.1:7447", namespace=r.namespace) as robot:
...         robot.torso.move_joint([0.0, 0.2, -0.2]).result(timeout=30)
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Final, Literal

import zenoh

from schemas import GatewayInfo

from ..transport import Node
from ..transport.errors import PayloadError, ServiceError
from ..transport.keys import DEFAULT_ENDPOINT
from ..transport.query import decode_reply
from .connection import open_node

#: every gateway's liveliness token and info queryable, whatever its namespace
ALIVE_KEYS: Final = "**/_gateway/alive"
INFO_KEYS: Final = "**/_gateway/info"
#: how many times :class:`Fleet` asks a new token's info before it gives up on it
ASK_TRIES: Final = 3


@dataclass(frozen=True)
class FleetRobot:
    """One gateway on the network: its namespace, its ``_gateway/info`` and when that
    answered (``seen``, this machine's ``time.time()``)."""

    namespace: str
    info: GatewayInfo
    seen: float

    def as_dict(self) -> dict[str, Any]:
        """The fields ``rgw fleet --json`` prints, one object per robot."""
        i = self.info
        return {
            "namespace": self.namespace,
            "backend": i.backend,
            "end_effectors": i.end_effectors,
            "system_mode": i.system_mode,
            "robot_status": i.robot_status,
            "read_only": i.read_only,
            "names": i.names,
            "clock": i.clock,
            "version": i.version,
            "contract_version": i.contract_version,
            "locators": list(i.locators),
            "last_seen": self.seen,
        }


@dataclass(frozen=True)
class FleetEvent:
    """A robot joined (its token appeared and its info answered), left (its token went)
    or changed (``Fleet.refresh`` found new info)."""

    kind: Literal["joined", "left", "changed"]
    namespace: str
    robot: FleetRobot | None
    at: float


def namespace_of(key: str) -> str | None:
    """``r1/_gateway/alive`` -> ``r1``, ``_gateway/info`` -> ``""``; None for another key."""
    parts = str(key).split("/")
    if len(parts) < 2 or parts[-2] != "_gateway":
        return None
    return "/".join(parts[:-2])


def _endpoints(locator: str | Sequence[str]) -> list[str]:
    return [locator] if isinstance(locator, str) else list(locator)


def _info_replies(node: Node, key: str, timeout: float) -> dict[str, FleetRobot]:
    """Every answer to ``key`` (a wildcard), keyed by the namespace it came from."""
    out: dict[str, FleetRobot] = {}
    replies = node.session.get(
        key + "?encoding=msgpack",
        timeout=timeout,
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
    )
    for reply in replies:
        if reply.ok is None:
            continue  # Zenoh's own "timeout", or an error: not a gateway's info
        ns = namespace_of(str(reply.ok.key_expr))
        if ns is None:
            continue
        try:
            info = decode_reply(reply, GatewayInfo)
        except (PayloadError, ServiceError):
            continue  # something that is not a robot-gateway answered there
        if info is not None:
            out[ns] = FleetRobot(ns, info, time.time())
    return out


def _alive(node: Node, timeout: float) -> set[str]:
    found = set()
    for reply in node.session.liveliness().get(ALIVE_KEYS, timeout=timeout):
        if reply.ok is not None:
            ns = namespace_of(str(reply.ok.key_expr))
            if ns is not None:
                found.add(ns)
    return found


def discover(
    locator: str | Sequence[str] = DEFAULT_ENDPOINT,
    timeout: float = 2.0,
    *,
    config_file: str | None = None,
) -> list[FleetRobot]:
    """The robots reachable through ``locator`` (a router, or a gateway's own listener),
    sorted by namespace: those whose liveliness token is there and whose
    ``_gateway/info`` answered within ``timeout`` seconds (the queries end as soon as
    every gateway has answered). GatewayNotFound when nothing accepts the connection.
    """
    if timeout <= 0:
        raise ValueError(f"timeout must be > 0 s, got {timeout}")
    node = open_node(_endpoints(locator), "", "msgpack", config_file, 0.0)
    try:
        alive = _alive(node, timeout)
        robots = _info_replies(node, INFO_KEYS, timeout)
    finally:
        node.close()
    return [robots[ns] for ns in sorted(robots) if ns in alive]


class Fleet:
    """The robots through ``locator``, kept up to date from their liveliness tokens:
    a robot joins when its token appears and its info answers, and leaves when the token
    goes. ``events()`` yields each :class:`FleetEvent` (those already there first, as
    ``joined``); :attr:`robots` is the current list. Use it in a ``with`` block."""

    def __init__(
        self,
        locator: str | Sequence[str] = DEFAULT_ENDPOINT,
        *,
        timeout: float = 2.0,
        config_file: str | None = None,
    ) -> None:
        if timeout <= 0:
            raise ValueError(f"timeout must be > 0 s, got {timeout}")
        self.timeout = timeout
        self._node = open_node(_endpoints(locator), "", "msgpack", config_file, 0.0)
        self._lock = threading.Lock()
        self._robots: dict[str, FleetRobot] = {}
        self._present: set[str] = set()
        self._tries: dict[str, int] = {}
        self._events: queue.Queue[FleetEvent | None] = queue.Queue()
        # Info is asked off Zenoh's thread (a query from a callback would wait on it).
        self._asks: queue.Queue[str | None] = queue.Queue()
        self._worker = threading.Thread(target=self._ask_loop, name="fleet-info", daemon=True)
        self._worker.start()
        self._sub = self._node.session.liveliness().declare_subscriber(
            ALIVE_KEYS, self._on_token, history=True
        )

    @property
    def robots(self) -> list[FleetRobot]:
        with self._lock:
            return [self._robots[ns] for ns in sorted(self._robots)]

    def events(self, timeout: float | None = None) -> Iterator[FleetEvent]:
        """Each event as it happens; ends after ``timeout`` seconds without one (None:
        never) or when the fleet is closed."""
        while True:
            try:
                ev = self._events.get(timeout=timeout)
            except queue.Empty:
                return
            if ev is None:
                return
            yield ev

    def refresh(self) -> None:
        """Ask every present robot's info again (a ``changed`` event where it differs)."""
        with self._lock:
            present = sorted(self._present)
        for ns in present:
            self._asks.put(ns)

    def close(self) -> None:
        self._asks.put(None)
        self._events.put(None)
        with contextlib.suppress(Exception):  # already gone with the session
            self._sub.undeclare()  # type: ignore[no-untyped-call]  # zenoh stub
        self._node.close()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on_token(self, sample: zenoh.Sample) -> None:
        ns = namespace_of(str(sample.key_expr))
        if ns is None:
            return
        if sample.kind == zenoh.SampleKind.DELETE:
            with self._lock:
                self._present.discard(ns)
                gone = self._robots.pop(ns, None)
            if gone is not None:
                self._events.put(FleetEvent("left", ns, gone, time.time()))
            return
        with self._lock:
            self._present.add(ns)
        self._asks.put(ns)

    def _ask_loop(self) -> None:
        while True:
            ns = self._asks.get()
            if ns is None or self._node.closed:
                return
            key = f"{ns}/_gateway/info" if ns else "_gateway/info"
            try:
                found = _info_replies(self._node, key, self.timeout).get(ns)
            except zenoh.ZError:
                return  # the session closed under the query
            with self._lock:
                if ns not in self._present:
                    continue  # it left meanwhile
                if found is None:
                    # a gateway that holds its token answers its info; one busy starting
                    # may miss a timeout: ask again, a few times (then it stays unlisted)
                    tries = self._tries[ns] = self._tries.get(ns, 0) + 1
                    if tries < ASK_TRIES:
                        self._asks.put(ns)
                    continue
                self._tries.pop(ns, None)
                before = self._robots.get(ns)
                self._robots[ns] = found
            if before is None:
                self._events.put(FleetEvent("joined", ns, found, time.time()))
            elif before.info != found.info:
                self._events.put(FleetEvent("changed", ns, found, time.time()))
