"""The asking side of a :class:`~.node.Node`: one ``get`` with the wire's conventions,
and a reply decoded (split from ``node.py``)."""

from __future__ import annotations

from typing import Any, TypeVar

import msgspec
import zenoh

from schemas import ErrorReply

from .codec import CODEC, Format, PayloadError, format_of
from .errors import ServiceError
from .limits import INPUT_LIMITS, input_class, too_large
from .publisher import _bytes, encoding_of

T = TypeVar("T", bound=msgspec.Struct)


def get(
    session: zenoh.Session,
    key: str,
    request: object | None,
    timeout: float,
    fmt: Format,
    handler: Any,
) -> Any:
    """``session.get`` of ``key`` with ``request`` encoded as ``fmt`` (a query with no
    payload asks for its reply's encoding with ``?encoding=``), at command priority.

    A request longer than the gateway accepts for ``key``'s class raises PayloadError
    ``too_large`` here, before anything is sent: past Zenoh's message limit the gateway
    would never see it, and the query would only time out once it had all crossed."""
    payload = CODEC.encode(request, fmt) if request is not None else None
    if payload is not None and len(payload) > INPUT_LIMITS[klass := input_class(key)]:
        raise PayloadError("too_large", f"{key}: {too_large(len(payload), klass)}; not sent")
    params = "" if payload is not None else f"?encoding={fmt}"
    kw: dict[str, Any] = {} if handler is None else {"handler": handler}
    return session.get(
        key + params,
        payload=payload,
        encoding=encoding_of(fmt) if payload else None,
        timeout=timeout,
        target=zenoh.QueryTarget.BEST_MATCHING,
        priority=zenoh.Priority.INTERACTIVE_HIGH,
        express=True,
        **kw,
    )


def decode_reply(reply: zenoh.Reply, response_type: type[T]) -> T | None:
    """A reply decoded as ``response_type``; ServiceError for a ``reply_err``; None for
    Zenoh's own "timeout" error (nobody answered in time)."""
    if reply.ok is not None:
        body = _bytes(reply.ok.payload)
        return CODEC.decode(body, response_type, format_of(str(reply.ok.encoding), body))
    rerr = reply.err
    assert rerr is not None  # a reply is ok or err
    body = _bytes(rerr.payload)
    try:
        err = CODEC.decode(body, ErrorReply, format_of(str(rerr.encoding), body))
    except PayloadError:
        text = body.decode("utf-8", "replace")
        if text.strip().lower() == "timeout":
            return None
        raise ServiceError("error", text) from None
    raise ServiceError(err.code, err.message, err.field)
