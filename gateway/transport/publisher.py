"""The topic side of a :class:`~.node.Node`: the QoS classes, the encodings and the
:class:`Publisher` (split from ``node.py``; the node re-exports all of it)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Final

import zenoh

from .codec import CODEC, MIME, Format, PayloadError, format_of
from .limits import INPUT_LIMITS, too_large

if TYPE_CHECKING:
    from .node import Node

#: Transport classes per ``qos`` of the catalog. Commands and state are express (not
#: batched) at high priority, so they never wait behind images; images are best effort
#: and dropped under congestion rather than delaying anything.
QOS: Final[dict[str, dict[str, Any]]] = {
    "command": dict(
        priority=zenoh.Priority.INTERACTIVE_HIGH,
        express=True,
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
    ),
    "state": dict(
        priority=zenoh.Priority.DATA_HIGH,
        express=True,
        congestion_control=zenoh.CongestionControl.DROP,
        reliability=zenoh.Reliability.RELIABLE,
    ),
    "sensor": dict(
        priority=zenoh.Priority.DATA,
        express=False,
        congestion_control=zenoh.CongestionControl.DROP,
        reliability=zenoh.Reliability.RELIABLE,
    ),
    "image": dict(
        priority=zenoh.Priority.DATA_LOW,
        express=False,
        congestion_control=zenoh.CongestionControl.DROP,
        reliability=zenoh.Reliability.BEST_EFFORT,
    ),
}


def encoding_of(fmt: Format) -> zenoh.Encoding:
    return zenoh.Encoding(MIME[fmt])


def _bytes(z: zenoh.ZBytes | None) -> bytes:
    return z.to_bytes() if z is not None else b""


def query_format(query: zenoh.Query, payload: bytes, default: Format) -> Format:
    """A reply uses the encoding of its query; a query with no payload may ask for one
    with the selector parameter ``encoding=json`` (or ``msgpack``)."""
    if payload:
        return format_of(str(query.encoding), payload)
    asked = query.parameters.get("encoding") if query.parameters is not None else None
    if asked in ("json", "msgpack"):
        return asked  # type: ignore[return-value]
    return default


class Publisher:
    """Puts one type of message on one key, with the QoS of its class."""

    def __init__(self, node: Node, key: str, qos: str) -> None:
        self._codec = CODEC
        self._fmt = node.output_format
        self._pub = node.session.declare_publisher(
            key, encoding=encoding_of(self._fmt), **QOS.get(qos, QOS["state"])
        )
        self.key = key
        #: A command longer than the gateway accepts is refused here, unsent.
        self._limit = INPUT_LIMITS["command"] if qos == "command" else None

    def put(self, msg: object) -> None:
        """Encode and send ``msg``; a command over the gateway's limit raises PayloadError
        ``too_large`` and is not sent (the gateway would refuse it by its length)."""
        payload = self._codec.encode(msg, self._fmt)
        if self._limit is not None and len(payload) > self._limit:
            message = f"{self.key}: {too_large(len(payload), 'command')}; not sent"
            raise PayloadError("too_large", message)
        self._pub.put(payload)

    @property
    def matching(self) -> bool:
        """Whether any subscriber matches this key now (Zenoh's matching status)."""
        status = self._pub.matching_status  # a MatchingStatus (the stubs say bool)
        return bool(getattr(status, "matching", status))

    def put_bytes(self, payload: bytes) -> None:
        self._pub.put(payload)

    def close(self) -> None:
        self._pub.undeclare()
