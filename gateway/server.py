"""The gateway: serves every catalog endpoint on Zenoh and routes it to its provider.

For each endpoint of the catalog under the chosen names profile, the gateway declares
the publisher, subscriber, service or action of the wire contract, decodes and checks
every input (a bad one gets a ``reply_err``, a refused goal or an ``_gateway/events``
record, and reaches no provider), and hands the valid ones to the provider that claims
the endpoint's plain name. Endpoints no provider claims are still served and answer
that they are unavailable, so a client gets an error, not a silence.

>>> with Gateway(NullBackend(), listen=["tcp/127.0.0.1:7447"]) as gw:   # doctest: +SKIP
...     gw.wait()
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import msgspec

import gateway
from schemas import (
    ACTIONS,
    CONTRACT_VERSION,
    ENDPOINTS,
    GATEWAY_TOPICS,
    SERVICES,
    Clock,
    CommandError,
    Endpoint,
    EndpointInfo,
    GatewayInfo,
    ServiceType,
    String,
    Time,
    message_type,
    served,
)
from schemas.catalog import READ_ONLY_SERVICES, Profile
from schemas.gateway_topics import gateway_topic_name
from schemas.protocol import SimReply

from . import children
from .provider import Backend, Provider, Unavailable
from .supervisor import NodeHost, Supervisor
from .tf import READS as TF_READS
from .tf import TF, TF_STATIC, TfPublisher
from .transport import ActionServer, Format, GoalRejected, Node, PayloadError, ServiceError
from .transport.config import DEFAULT_ENDPOINT, Mode
from .transport.keys import client_token, gateway_key, key_of
from .transport.limits import ZENOH_MAX_MESSAGE

log = logging.getLogger("robot_gateway")

SYSTEM_STATUS, ROBOT_STATE = "/supervisor/system_status", "/feedback/robot_server_state"
READ_ONLY = "this gateway is read-only (--read-only): it refuses every command and goal"


class Gateway:
    """One robot on one Zenoh session.

    ``backend`` owns the robot and the clock; ``providers`` (the supervisor by default)
    take the endpoints they claim before the backend does. ``names`` is ``"sim"`` (the
    twins of sections 1-3) or ``"plain"``; ``namespace`` prefixes every key.
    """

    def __init__(
        self,
        backend: Backend,
        *,
        names: Profile = "sim",
        namespace: str = "",
        listen: Sequence[str] | None = None,
        connect: Sequence[str] | None = None,
        config_file: str | None = None,
        mode: Mode | None = None,
        output_format: Format = "msgpack",
        providers: Sequence[Provider] | None = None,
        state_dir: Path | None = None,
        node: Node | None = None,
        read_only: bool = False,
    ) -> None:
        if names not in ("sim", "plain"):
            raise ValueError(f"names must be 'sim' or 'plain', got {names!r}")
        self.backend = backend
        self.names: Profile = names
        #: Refuse every command, changing service and goal (for monitoring and demos).
        self.read_only = read_only
        self.state_dir = state_dir
        companions = backend.companions(state_dir)
        if providers is None and Supervisor.provides <= backend.provides:
            providers = []  # the robot's own supervisor, forwarded by the backend
        if providers is None:
            nodes = next((p for p in companions if isinstance(p, NodeHost)), None)
            providers = [
                Supervisor(
                    state_file=state_dir / "supervisor.json" if state_dir else None,
                    nodes=nodes,
                    initial_startup=backend.initial_startup_mode(),
                )
            ]
        self.providers: list[Provider] = [*providers, *companions, backend]
        self.node = node or Node.open(
            mode=mode,
            listen=listen,
            connect=connect,
            config_file=config_file,
            namespace=namespace,
            output_format=output_format,
            max_message_size=ZENOH_MAX_MESSAGE,
            fallback_listen=(DEFAULT_ENDPOINT,),
        )
        self.owner: dict[str, Provider | None] = {}
        self._publishers: dict[str, Any] = {}
        self._taps: dict[str, list[Callable[[msgspec.Struct], None]]] = {}
        self._served_as: dict[str, str] = {}
        self._closed = threading.Event()
        self._tf: TfPublisher | None = None  # before _declare: info may be asked at once
        for e in ENDPOINTS:
            self.owner[e.name] = next((p for p in self.providers if e.name in p.provides), None)
        #: (system mode, robot status), newest first seen: see _overview_from
        self._overview: tuple[str, str] = ("", "")
        for name in (SYSTEM_STATUS, ROBOT_STATE):
            self.tap(name, self._overview_from(name))
        self._declare()
        tree = backend.frame_tree()
        if tree is not None:
            self._tf = TfPublisher(self.node, tree, self.now)
        if tree is None:
            self.node.queryable(
                gateway_key("robot_description", namespace), self._on_robot_description
            )
        try:
            self._start_providers()
        except BaseException:  # a part that did not start: nothing is left running
            self.close()
            raise

    # --- Hub, for providers ---------------------------------------------------------

    def publish(self, name: str, msg: msgspec.Struct) -> None:
        if name == TF and self._tf is not None:
            self._tf.add(msg)  # one tree: merged into the frame tree's own messages
            return
        pub = self._publishers.get(name)
        if pub is None:
            raise KeyError(f"{name} is not a topic the robot publishes")
        pub.put(msg)
        if self._tf is not None:
            self._tf.observe(name, msg)
        for fn in self._taps.get(name, ()):
            fn(msg)

    def watched(self, name: str) -> bool:
        pub = self._publishers.get(name)
        return pub is not None and pub.matching

    def wanted(self, name: str) -> bool:
        # the readers here are every tap (the overview's, a provider's) and the frame
        # tree's inputs: both see a message only once the backend has it
        if name in self._taps or (self._tf is not None and name in TF_READS):
            return True
        return self.watched(name)

    def tap(self, name: str, fn: Callable[[msgspec.Struct], None]) -> None:
        self._taps.setdefault(name, []).append(fn)

    def report(
        self, name: str, code: str, message: str, field: str = "", level: str = "error"
    ) -> None:
        self.node.report(
            self._served_as.get(name, name), code, message, field, level, stamp=self.now()
        )

    def now(self) -> Time:
        return self.backend.now()

    # --- declaration ----------------------------------------------------------------

    def _declare(self) -> None:
        node = self.node
        for served_name, e in served(self.names):
            self._served_as.setdefault(e.name, served_name)
            if e.kind == "pub":
                if e.name not in self._publishers:
                    self._publishers[e.name] = node.publisher(served_name, e.qos)
            elif e.kind == "sub":
                node.subscribe(
                    served_name,
                    message_type(e),
                    self._command_handler(e),
                    on_error=lambda n, err: node.report(
                        n, err.code, err.message, err.field, stamp=self.now()
                    ),
                    input_limit="command",
                )
            elif e.kind == "srv":
                node.serve(served_name, SERVICES[e.type], self._service_handler(e))
            else:
                ActionServer(
                    node,
                    served_name,
                    ACTIONS[e.type],
                    self._executor(e),
                    accept=self._acceptor(e),
                    clock=self.now,
                )
        if self.backend.clock == "sim":
            self._publishers["/clock"] = node.publisher("/clock", "state")
            for name, (req_type, handler) in self.backend.sim_services().items():
                node.serve(
                    f"_sim/{name}",
                    ServiceType(f"_sim/{name}", req_type, SimReply),
                    self._sim_handler(handler),
                    key=key_of(f"_sim/{name}", node.namespace),
                )
        for p in self.providers:
            for name, qos in p.extra_topics:
                if name not in self._publishers:
                    self._publishers[name] = node.publisher(name, qos)
        node.queryable(
            gateway_key("info", node.namespace), lambda q, _p, fmt: node.reply(q, self.info(), fmt)
        )
        node.declare_token(gateway_key("alive", node.namespace))
        if not self.read_only:  # a read-only gateway moves nothing, so nothing holds either
            node.watch_tokens(client_token("*", node.namespace), self._client_lost)

    def _client_lost(self, token: str) -> None:
        """A client that asked for ``stop_on_loss`` vanished: the whole robot holds."""
        if self._closed.is_set():
            return
        client = token.split("/")[-2]
        why = f"client {client} vanished (stop_on_loss): the whole robot holds"
        for p in self.providers:
            try:
                p.hold(why)
            except Exception:
                log.exception("%s could not hold", type(p).__name__)
        self.node.report(
            token,
            "client_lost",
            f"{why}: the base stopped within its limits, motions and streams ended, "
            "the queue dropped",
            level="warning",
            stamp=self.now(),
            log_as="client_lost",  # 2,000 vanished clients: a few lines and a count
        )

    def _sim_handler(self, handler: Any) -> Any:
        def handle(req: Any) -> msgspec.Struct:
            if self.read_only:
                raise ServiceError("read_only", READ_ONLY)
            try:
                out: msgspec.Struct = handler(req)
            except CommandError as err:
                raise ServiceError(err.code, str(err), err.field) from err
            return out

        return handle

    def _provider(self, e: Endpoint) -> Provider:
        p = self.owner[e.name]
        if p is None:
            raise Unavailable(f"{e.name} is not available on the {self.backend.name!r} backend")
        return p

    def _command_handler(self, e: Endpoint) -> Any:
        def handle(msg: Any) -> None:
            if self.read_only:
                self.report(e.name, "read_only", READ_ONLY)
                return
            try:
                self._provider(e).on_command(e.name, msg)
            except CommandError as err:
                self.report(e.name, err.code, str(err), err.field)
                return
            for fn in self._taps.get(e.name, ()):  # a client's command, once accepted
                fn(msg)

        return handle

    def _service_handler(self, e: Endpoint) -> Any:
        refuse = self.read_only and e.name not in READ_ONLY_SERVICES

        def handle(req: Any) -> msgspec.Struct:
            if refuse:
                raise ServiceError("read_only", READ_ONLY)
            try:
                return self._provider(e).call(e.name, req)
            except CommandError as err:
                raise ServiceError(err.code, str(err), err.field) from err

        return handle

    def _acceptor(self, e: Endpoint) -> Any:
        def accept(goal: Any) -> None:
            if self.read_only:
                raise GoalRejected("read_only", READ_ONLY)
            try:
                self._provider(e).accept(e.name, goal)
            except CommandError as err:
                raise GoalRejected(err.code, str(err), err.field) from err
            except PayloadError as err:
                raise GoalRejected(err.code, err.message, err.field) from err

        return accept

    def _executor(self, e: Endpoint) -> Any:
        def execute(goal: Any) -> msgspec.Struct | None:
            return self._provider(e).execute(e.name, goal)

        return execute

    def _on_robot_description(self, query: Any, _payload: bytes, fmt: Format) -> None:
        urdf = self.backend.robot_description()
        if urdf is None:
            self.node.reply_err(
                query,
                "unavailable",
                "_gateway/robot_description: the robot has given no URDF yet "
                "(its /robot_description)",
                "",
                fmt,
            )
        else:
            self.node.reply(query, String(data=urdf), fmt)

    def _start_providers(self) -> None:
        for p in self.providers:
            children.check_stopping(type(p).__name__)
            p.start(self)

    # --- info -----------------------------------------------------------------------

    def info(self) -> GatewayInfo:
        rates: dict[str, float] = {}
        for p in self.providers:
            rates.update((n, hz) for n, hz in p.rates().items() if self.owner.get(n) is p)
        eps = [
            EndpointInfo(
                name=n,
                key=self.node.key(n),
                kind=e.kind,
                type=e.type,
                plain_name=e.name,
                available=self._available(e.name),
                rate=rates.get(e.name, 0.0) if e.kind == "pub" else 0.0,
            )
            for n, e in served(self.names)
        ]
        return GatewayInfo(
            version=gateway.__version__,
            contract_version=CONTRACT_VERSION,
            backend=self.backend.name,
            clock=self.backend.clock,
            names=self.names,
            namespace=self.node.namespace,
            encoding=f"application/{self.node.output_format}",
            endpoints=eps,
            read_only=self.read_only,
            state_dir=str(self.state_dir.absolute()) if self.state_dir else "",
            upstream=self.backend.upstream,
            ros_domain_id=self.backend.ros_domain_id,
            ros_namespace=self.backend.ros_namespace,
            topics=self._own_topics(),
            end_effectors=self.backend.end_effectors,
            locators=list(self.node.listen),
            system_mode=self._overview[0],
            robot_status=self._overview[1],
        )

    def _own_topics(self) -> list[str]:
        """The topics of the gateway's own (``GATEWAY_TOPICS``) that it publishes."""
        have = {gateway_topic_name(n) for n in self._publishers} | {"_gateway/events"}
        if self._tf is not None:
            have |= {TF, TF_STATIC}
        return [t.name for t in GATEWAY_TOPICS if t.name in have]

    def _overview_from(self, name: str) -> Callable[[msgspec.Struct], None]:
        """Keep the newest system mode and robot status for ``_gateway/info``."""

        def keep(msg: msgspec.Struct) -> None:
            mode, status = self._overview
            if name == SYSTEM_STATUS:
                mode = getattr(getattr(msg, "current_mode", None), "mode_name", mode)
            else:
                status = getattr(msg, "status", status)
            self._overview = (mode, status)

        return keep

    def _available(self, name: str) -> bool:
        p = self.owner[name]
        return p is not None and p.available(name)

    def publish_clock(self, t: Time) -> None:
        """Called by a simulated backend as simulation time advances."""
        pub = self._publishers.get("/clock")
        if pub is not None:
            pub.put(Clock(clock=t))

    # --- life -----------------------------------------------------------------------

    def wait(self, timeout: float | None = None) -> bool:
        return self._closed.wait(timeout)

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        for p in self.providers:
            try:
                p.closing()
            except Exception:
                log.exception("closing %s failed", type(p).__name__)
        for p in reversed(self.providers):
            try:
                p.stop()
            except Exception:
                log.exception("stopping %s failed", type(p).__name__)
        if self._tf is not None:
            self._tf.close()
        self.node.close()

    def __enter__(self) -> Gateway:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
