"""A Zenoh session speaking the wire contract: topics, services, events and liveliness.

A :class:`Node` is used by both sides. The gateway publishes state, subscribes to
commands and serves services; a client does the reverse. Every payload is encoded with
``Codec`` and carries its encoding.

>>> from gateway.transport import Node
>>> from schemas import String
>>> with Node.open(listen=["tcp/127.0.0.1:0"]) as node:   # doctest: +SKIP
...     pub = node.publisher("/camera/kfc_calib_data", String, qos="sensor")
...     pub.put(String(data="{}"))
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import msgspec
import zenoh

from schemas import ErrorReply, Event, SendGoalResponse, ServiceType, Time

from .codec import CODEC, Format, PayloadError, format_of
from .config import Mode, connect_endpoints, listen_endpoints, make_config
from .errors import ServiceError, Timeout
from .keys import check_namespace, gateway_key, key_of
from .limits import (
    FIELD_LIMIT,
    INPUT_LIMITS,
    InputClass,
    RefusalLog,
    clip,
    input_class,
    too_large,
)
from .liveliness import watch
from .publisher import QOS, Publisher, _bytes, encoding_of, query_format
from .query import decode_reply, get
from .scheduler import Scheduler

__all__ = ["QOS", "Node", "Publisher", "_bytes", "encoding_of", "query_format"]

log = logging.getLogger("robot_gateway.transport")

T = TypeVar("T", bound=msgspec.Struct)


class Node:
    """One Zenoh session with a namespace, an output format and the wire conventions."""

    def __init__(
        self,
        session: zenoh.Session,
        namespace: str = "",
        output_format: Format = "msgpack",
        workers: int = 8,
    ) -> None:
        self.session = session
        self.namespace = check_namespace(namespace)
        self.output_format: Format = output_format
        self._declared: list[Any] = []
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="rgw-svc")
        self._events: Publisher | None = None
        self._reply_keys: dict[int, str] = {}
        self._closed = False
        #: Timers for retries and re-asks (one thread for the whole node, started on use).
        self.scheduler = Scheduler("rgw-timer")
        #: Refusals are logged at most a few times per endpoint and period.
        self.refusals = RefusalLog(log)
        #: How the session was opened (Node.open): where it listens and connects and its
        #: configuration file, for processes that join it (the cameras' renderer).
        self.listen: tuple[str, ...] = ()
        self.connect: tuple[str, ...] = ()
        self.config_file: str | None = None

    @classmethod
    def open(
        cls,
        mode: Mode | None = None,
        listen: Sequence[str] | None = None,
        connect: Sequence[str] | None = None,
        config_file: str | None = None,
        namespace: str = "",
        output_format: Format = "msgpack",
        max_message_size: int | None = None,
        fallback_listen: Sequence[str] = (),
    ) -> Node:
        """A node on a new session; see :func:`make_config` for what wins over what."""
        conf = make_config(mode, listen, connect, config_file, max_message_size, fallback_listen)
        node = cls(zenoh.open(conf), namespace, output_format)
        node.listen = tuple(listen_endpoints(conf))
        node.connect = tuple(connect_endpoints(conf))
        node.config_file = config_file
        return node

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def key(self, name: str) -> str:
        return key_of(name, self.namespace)

    @property
    def closed(self) -> bool:
        return self._closed

    def _keep(self, entity: Any) -> Any:
        with self._lock:
            self._declared.append(entity)
        return entity

    # --- topics ---------------------------------------------------------------------

    def publisher(self, name: str, qos: str = "state") -> Publisher:
        return self._keep(Publisher(self, self.key(name), qos))

    def subscribe(
        self,
        name: str,
        type_: type[T],
        callback: Callable[[T], None],
        on_error: Callable[[str, PayloadError], None] | None = None,
        input_limit: InputClass | None = None,
    ) -> zenoh.Subscriber[Any]:
        """Decode every sample on ``name`` as ``type_`` and hand it to ``callback``.

        With ``input_limit`` (the gateway's command topics: ``"command"``), a sample
        longer than that class allows is refused by its length, before it is copied or
        decoded; a client reading camera images passes none. A sample that does not
        decode (or breaks a command rule) goes to ``on_error`` with the endpoint name; by
        default it is logged. The callback runs on Zenoh's thread: keep it short.
        """
        codec = CODEC
        limit = INPUT_LIMITS[input_limit] if input_limit is not None else None
        klass: InputClass = input_limit or "command"

        def handler(sample: zenoh.Sample) -> None:
            try:
                if limit is not None and (size := len(sample.payload)) > limit:
                    raise PayloadError("too_large", too_large(size, klass))
                payload = _bytes(sample.payload)
                msg = codec.decode(payload, type_, format_of(str(sample.encoding), payload))
            except PayloadError as e:
                if on_error is not None:
                    on_error(name, e)
                else:
                    self.refusals(logging.WARNING, name, e.message)
                return
            try:
                callback(msg)
            except Exception:
                log.exception("%s: subscriber callback failed", name)

        return self._keep(self.session.declare_subscriber(self.key(name), handler))

    # --- events ---------------------------------------------------------------------

    def report(
        self,
        source: str,
        code: str,
        message: str,
        field: str = "",
        level: str = "error",
        stamp: Time | None = None,
        log_as: str = "",
    ) -> None:
        """Publish an event on ``_gateway/events`` and log it (rate limited per source,
        or per ``log_as`` when given: events whose sources are many names of one kind,
        such as every vanished client's token, share one budget of lines).

        The message and field are clipped: a refusal quotes only a short prefix of what
        it refuses, and this is the last guard."""
        message, field = clip(message), clip(field, FIELD_LIMIT)
        if self._events is None:
            self._events = self._keep(
                Publisher(self, gateway_key("events", self.namespace), "command")
            )
        ev = Event(
            stamp=stamp or Time.now(),
            level=level,
            source=source,
            code=code,
            message=message,
            field=field,
        )
        lvl = {"error": logging.ERROR, "warning": logging.WARNING}.get(level, logging.INFO)
        self.refusals(lvl, log_as or source, f"{source}: {message}" if log_as else message)
        self._events.put(ev)

    # --- services -------------------------------------------------------------------

    def serve(
        self,
        name: str,
        srv: ServiceType,
        handler: Callable[[Any], msgspec.Struct],
        *,
        key: str | None = None,
    ) -> zenoh.Queryable[Any]:
        """Serve ``name``: each valid request gets ``reply(handler(request))``; a request
        that does not decode gets ``reply_err({code, message, field})``; so does a handler
        that raises ``PayloadError`` or ``ServiceError``. Handlers run on a worker pool."""
        return self.queryable(
            key or self.key(name), lambda q, p, f: self._serve_one(name, srv, handler, q, p, f)
        )

    def queryable(
        self,
        key: str,
        fn: Callable[[zenoh.Query, bytes, Format], None],
        input_limit: InputClass | None = None,
        exact: bool | None = None,
    ) -> zenoh.Queryable[Any]:
        """A queryable whose work runs on the worker pool with the decoded format.

        A payload longer than its class allows (``input_limit``, by default the class
        of ``key``: a service, a goal, an action request) is refused by its length
        before it is copied: ``reply_err`` ``too_large``, or a goal not accepted.

        It acts only on a query for exactly ``key``: a wildcard query (``**``, what a
        Zenoh explorer sends) gets ``reply_err`` code ``bad_key`` and changes nothing.
        ``exact=False`` lets a read-only one answer wildcards; by default only
        ``_gateway/info`` does.
        """
        default = self.output_format
        klass = input_limit or input_class(key)
        limit = INPUT_LIMITS[klass]
        if exact is None:
            exact = key != gateway_key("info", self.namespace)

        def on_query(query: zenoh.Query) -> None:
            z = query.payload
            size = len(z) if z is not None else 0
            if size > limit:
                self._pool.submit(self._refuse_size, query, klass, size, default)
                return
            payload = _bytes(z)
            fmt = query_format(query, payload, default)
            if str(query.key_expr) != key and not exact:
                self._reply_keys[id(query)] = key
            elif exact and str(query.key_expr) != key:
                msg = (
                    f"{key} acts only on a query for its exact key, not {query.key_expr}: "
                    "nothing was done"
                )
                self._pool.submit(self.reply_err, query, "bad_key", msg, "", fmt)
                return
            self._pool.submit(self._guarded, fn, query, payload, fmt)

        return self._keep(self.session.declare_queryable(key, on_query))

    def _refuse_size(
        self, query: zenoh.Query, klass: InputClass, size: int, default: Format
    ) -> None:
        # The format from the encoding alone: the payload is not read at all.
        fmt = format_of(str(query.encoding), b"") if query.encoding is not None else default
        message = too_large(size, klass)
        name = str(query.key_expr)
        self.refusals(logging.WARNING, name, message)
        if klass == "goal":
            self.reply(query, SendGoalResponse(accepted=False, message=message), fmt)
        else:
            self.reply_err(query, "too_large", message, "", fmt)

    def _guarded(
        self,
        fn: Callable[[zenoh.Query, bytes, Format], None],
        query: zenoh.Query,
        payload: bytes,
        fmt: Format,
    ) -> None:
        try:
            fn(query, payload, fmt)
        except Exception as e:  # a bug must still answer the caller
            log.exception("query on %s failed", query.key_expr)
            self.reply_err(query, "internal", f"internal error: {e}", "", fmt)

    def _serve_one(
        self,
        name: str,
        srv: ServiceType,
        handler: Callable[[Any], msgspec.Struct],
        query: zenoh.Query,
        payload: bytes,
        fmt: Format,
    ) -> None:
        try:
            req = CODEC.decode(payload, srv.Request, fmt)
            resp = handler(req)
        except PayloadError as e:
            self.reply_err(query, e.code, e.message, e.field, fmt)
            return
        except ServiceError as e:
            self.reply_err(query, e.code, e.message, e.field, fmt)
            return
        self.reply(query, resp, fmt)

    def reply(self, query: zenoh.Query, obj: object, fmt: Format) -> None:
        # A wildcard query (only _gateway/info takes one) is answered on the real key.
        key = self._reply_keys.pop(id(query), None) or query.key_expr
        try:
            query.reply(key, CODEC.encode(obj, fmt), encoding=encoding_of(fmt))
        finally:
            query.drop()

    def reply_err(
        self, query: zenoh.Query, code: str, message: str, field: str, fmt: Format
    ) -> None:
        self._reply_keys.pop(id(query), None)
        err = ErrorReply(code=code, message=clip(message), field=clip(field, FIELD_LIMIT))
        try:
            query.reply_err(
                CODEC.encode(err, fmt),
                encoding=encoding_of(fmt),
            )
        finally:
            query.drop()

    def call(
        self,
        name: str,
        srv: ServiceType,
        request: msgspec.Struct | None = None,
        timeout: float = 5.0,
        fmt: Format | None = None,
    ) -> Any:
        """Call a service and return its response; raises ServiceError on ``reply_err``
        and TimeoutError when nothing answers."""
        return self.query(self.key(name), srv.Response, request, timeout, fmt)

    def query(
        self,
        key: str,
        response_type: type[T],
        request: object | None = None,
        timeout: float = 5.0,
        fmt: Format | None = None,
    ) -> T:
        """Ask ``key`` and return the first reply decoded as ``response_type``; raises
        ServiceError on ``reply_err`` and Timeout when nothing answers."""
        for reply in self._get(key, request, timeout, fmt, None):
            out = self.decode_reply(reply, response_type)
            if out is not None:
                return out
            break  # Zenoh's own "timeout" error: nobody answered in time
        raise Timeout("timeout", f"no reply from {key} within {timeout:g} s")

    def query_callback(
        self,
        key: str,
        request: object | None,
        on_reply: Callable[[zenoh.Reply], None],
        on_done: Callable[[], None],
        timeout: float,
        fmt: Format | None = None,
    ) -> None:
        """Ask ``key`` without blocking: ``on_reply`` runs for each reply and ``on_done``
        once the query has ended (answered, timed out, or nobody there), both on Zenoh's
        thread (directly: an indirect callback would cost a Python thread per query in
        flight), so both must be short. Decode a reply with :meth:`decode_reply`."""
        handler = zenoh.handlers.Callback(on_reply, on_done, indirect=False)
        self._get(key, request, timeout, fmt, handler)

    def _get(
        self,
        key: str,
        request: object | None,
        timeout: float,
        fmt: Format | None,
        handler: Any,
    ) -> Any:
        return get(self.session, key, request, timeout, fmt or self.output_format, handler)

    decode_reply = staticmethod(decode_reply)

    # --- liveliness -----------------------------------------------------------------

    def declare_token(self, key: str) -> zenoh.LivelinessToken:
        return self._keep(self.session.liveliness().declare_token(key))

    def watch_tokens(self, key: str, on_gone: Callable[[str], None]) -> Any:
        """Follow the liveliness tokens matching ``key`` (see :func:`.liveliness.watch`)."""
        return self._keep(watch(self.session, key, on_gone, lambda: self._closed))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        with self._lock:
            declared, self._declared = self._declared, []
        for d in reversed(declared):
            try:
                if hasattr(d, "close"):
                    d.close()
                else:
                    d.undeclare()
            except Exception:  # already gone with the session
                pass
        self.scheduler.close()
        self._pool.shutdown(wait=False, cancel_futures=True)
        self.refusals.close()
        self.session.close()
