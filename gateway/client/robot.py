"""The generic face of the SDK: :class:`Robot` and :func:`connect`.

Every endpoint of the catalog by its name: ``subscribe``/``next``/``stream`` for what
the robot publishes, ``publish`` for commands, ``call`` for services, ``send_goal`` and
``action`` for actions. Names may be plain (``/feedback/joint``) or sim twins
(``/feedback/joint_sim``): the client maps them to what the gateway serves. Messages may
be Structs or plain dicts; either is checked against the catalog type before it is sent.
The typed parts (``robot.left_arm`` ...) are built on these (:mod:`.parts`).
"""

from __future__ import annotations

import contextlib
import difflib
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Literal, TypeVar, overload

import msgspec

import schemas as _S
from schemas import (
    ACTIONS,
    BY_NAME,
    GATEWAY_TOPICS,
    MESSAGES,
    SERVICES,
    SYSTEM_MODES,
    ChangeSystemMode_Goal,
    Endpoint,
    Event,
    GatewayInfo,
    GetResultResponse,
    gateway_topic,
    message_type,
)

from ..transport import DEFAULT_ENDPOINT, ActionClient, Format, Node
from ..transport.codec import translate
from ..transport.errors import (
    EndpointUnavailable,
    GatewayError,
    GatewayLost,
    GatewayNotFound,
    Timeout,
    UnknownName,
)
from ..transport.keys import client_token
from .connection import Connection, ConnectionState, check_contract, open_node, query_info
from .goals import Goal
from .handles import MOVE
from .parts import FIRST_WAIT, Arm, Base, Feeds, Gripper, Group, Hand, Joints, Torso
from .state import RobotState
from .subscription import Subscription

T = TypeVar("T")

#: Every Robot not closed yet, closed at interpreter exit (see _close_at_exit). Held
#: strongly: a dropped Robot's session goes on (its callbacks' threads hold it) until closed.
_OPEN: set[Robot] = set()


def _close_at_exit() -> None:
    """Close what a script left open, so that it exits: Zenoh runs each subscriber's
    callbacks on a thread of its own that is not a daemon, and the interpreter joins
    those before ``atexit`` runs, so a session nobody closed kept the process alive for
    ever. ``threading._register_atexit`` runs before that join (concurrent.futures ends
    its workers the same way)."""
    for robot in list(_OPEN):
        with contextlib.suppress(Exception):  # exiting: one failed close must not stop the rest
            robot.close()


threading._register_atexit(_close_at_exit)  # type: ignore[attr-defined]


def _system_mode(value: Any) -> Any:
    """``target_mode`` as the CLI takes it too: a SystemMode, or its number (``3``) or
    name (``"MAPPING"``), which mean ``{"mode": 3}``; anything else is left for the
    catalog's check to refuse by name."""
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        return value
    if isinstance(value, str):
        by_name = {name: n for n, name in SYSTEM_MODES.items()}
        if value.strip().upper() not in by_name:
            return value
        value = by_name[value.strip().upper()]
    return {"mode": value}


class Robot:
    """A connection to one gateway (see :func:`connect`); a context manager."""

    def __init__(
        self,
        node: Node,
        info: GatewayInfo,
        reconnect: bool = True,
        max_state_age: float = 0.5,
        stop_on_loss: bool = False,
    ) -> None:
        self.node = node
        self.connection = Connection(node, info, reconnect)
        #: With ``stop_on_loss``, this client's liveliness token: when it vanishes (the
        #: process dies, the link is lost, or the client closes) the gateway brings the
        #: whole robot to a standstill. None without it.
        self.stop_on_loss_token: str | None = None
        if stop_on_loss:
            self.stop_on_loss_token = client_token(uuid.uuid4().hex, node.namespace)
            node.declare_token(self.stop_on_loss_token)
        self._served = {e.plain_name: e.name for e in info.endpoints}
        self._publishers: dict[str, Any] = {}
        self._actions: dict[str, ActionClient] = {}
        self._subs: list[tuple[Subscription, str, type[Any]]] = []
        self._lock = threading.Lock()
        self.connection.on_back(self._redeclare)
        self.connection.on_end(self._end)
        #: How old ``robot.state`` (and the parts' feedback) may be before StaleState.
        self.max_state_age = max_state_age
        self._feeds = Feeds(self)
        self.left_arm = Arm(self, "Primary")
        self.right_arm = Arm(self, "Secondary")
        self.both_arms = Arm(self, "BothArms")
        self.torso = Torso(self, "Torso")
        self.whole_body = Group(self, "WholeBody")
        self.neck = Joints(self, ("NECK1", "NECK2"))
        self.waist = Joints(self, ("WAIST",))
        self.left_hand, self.right_hand = Hand(self, "left"), Hand(self, "right")
        self.left_gripper, self.right_gripper = Gripper(self, "left"), Gripper(self, "right")
        self.base = Base(self)
        _OPEN.add(self)

    @property
    def info(self) -> GatewayInfo:
        """What the gateway said on ``_gateway/info`` (asked again after a restart)."""
        return self.connection.info

    @property
    def connection_state(self) -> ConnectionState:
        """CONNECTED, LOST (the gateway is away; the client waits for it) or CLOSED."""
        return self.connection.state

    @property
    def state(self) -> RobotState:
        """The controller's newest state as numpy arrays; StaleState if it is older than
        ``max_state_age`` (the client does not act on old state)."""
        return self._state()

    def _state(self, first: float = FIRST_WAIT) -> RobotState:
        """``state``, waiting up to ``first`` s for the first message (0: what is cached,
        for the async face, which never blocks its loop)."""
        s = self._feeds.get("/feedback/robot_server_state")
        msg = self._feeds.latest("/feedback/robot_server_state", self.max_state_age, first)
        return RobotState.of(msg, s.received_at)

    def stop(self, timeout: float = 10.0) -> Any:
        """StopMove: stop the current motion at once and drop the queue (ruling 6);
        returns the MoveRobot Result."""
        goal = {"type": "StopMove", "motion_group": "WholeBody"}
        return self.action(MOVE, goal, timeout=timeout).result

    def wait_connected(self, timeout: float = 10.0) -> None:
        """Return once the gateway is there; GatewayLost after ``timeout`` seconds."""
        self.connection.wait_connected(timeout)

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the session; a goal still awaited raises GatewayLost ("closed"). A script
        that never calls it (no ``with``) is closed at interpreter exit."""
        _OPEN.discard(self)
        self.connection.close()
        self._end(GatewayLost("closed", "the client was closed while waiting"))
        self.node.close()

    # --- names ------------------------------------------------------------------------

    def resolve(self, name: str) -> tuple[str, Endpoint]:
        """The served name and catalog entry for a plain or twin name."""
        e = BY_NAME.get(name)
        if e is None:
            raise _unknown(name)
        if name in e.aliases:
            return name, e
        return self._served.get(e.name, e.served_name(self.info.names)), e  # type: ignore[arg-type]

    def available(self, name: str) -> bool:
        """Whether the gateway serves ``name`` now (its ``_gateway/info`` says so)."""
        served, _ = self.resolve(name)
        return any(e.name == served and e.available for e in self.info.endpoints)

    @staticmethod
    def _as(type_: type[T], msg: Any) -> T:
        """``msg`` as ``type_``, checked; a PayloadError (a ValueError) names the field."""
        if isinstance(msg, type_):
            return msg
        if type_ is ChangeSystemMode_Goal and isinstance(msg, dict):
            msg = {**msg, "target_mode": _system_mode(msg.get("target_mode"))}
        try:
            return msgspec.convert(msg, type_)
        except msgspec.ValidationError as e:
            raise translate(e, type_) from e

    # --- topics -----------------------------------------------------------------------

    def subscribe(
        self, name: str, callback: Callable[[Any], None] | None = None, keep: int = 100
    ) -> Subscription:
        """Messages of a topic (see :class:`Subscription`); follows the gateway across
        restarts, even if it comes back serving other names."""
        served, type_ = self._topic(name)
        s = Subscription(callback, keep)
        self._declare(s, served, type_)
        with self._lock:
            self._subs.append((s, name, type_))

        def undeclare() -> None:
            with self._lock:
                self._subs[:] = [t for t in self._subs if t[0] is not s]
            sub, s.sub = s.sub, None
            if sub is not None and not self.node.closed:
                sub.undeclare()

        s._undeclare = undeclare
        return s

    def _topic(self, name: str) -> tuple[str, type[Any]]:
        """The served name and message type of a topic: an endpoint the robot publishes,
        or a topic of the gateway's own (``/map``, ``/tf``, ``_gateway/navigation``,
        ``_sim/ground_truth``: ``schemas.GATEWAY_TOPICS``)."""
        if name not in BY_NAME and (g := gateway_topic(name)) is not None:
            if self.info.topics and g.name not in self.info.topics:
                raise EndpointUnavailable(
                    "unavailable",
                    f"{name}: this gateway (backend {self.info.backend!r}) does not publish "
                    f"it; it publishes {', '.join(self.info.topics)}",
                )
            return g.name, MESSAGES[g.type]
        served, e = self.resolve(name)
        if e.kind != "pub":
            raise ValueError(f"{name} is a {e.kind}, not a topic the robot publishes")
        return served, message_type(e)

    def _declare(self, s: Subscription, served: str, type_: type[Any]) -> None:
        s.sub = self.node.subscribe(served, type_, s._on)

    # --- next's typed overloads: `python -m gateway.client.typed` writes them ---
    @overload
    def next(
        self,
        name: Literal[
            "/camera_l/color/camera_info",
            "/camera_r/color/camera_info",
            "/orbbec/front/camera_info",
            "/orbbec/rear/camera_info",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.CameraInfo: ...
    @overload
    def next(
        self,
        name: Literal["/camera/kfc_compressed"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.CompressedImage: ...
    @overload
    def next(
        self,
        name: Literal[
            "/feedback/gripper/left",
            "/feedback/gripper/right",
            "/feedback_sim/gripper/left",
            "/feedback_sim/gripper/right",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.GripperState: ...
    @overload
    def next(
        self,
        name: Literal[
            "/feedback/hand/left",
            "/feedback/hand/right",
            "/feedback_sim/hand/left",
            "/feedback_sim/hand/right",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.HandState: ...
    @overload
    def next(
        self,
        name: Literal[
            "/camera/left_eye",
            "/camera/left_eye_resize",
            "/camera/right_eye",
            "/camera/right_eye_resize",
            "/camera_l/color/image_rect_raw",
            "/camera_l/depth/image_rect_raw",
            "/camera_r/color/image_rect_raw",
            "/camera_r/depth/image_rect_raw",
            "/orbbec/front/depth",
            "/orbbec/front/rgb",
            "/orbbec/rear/depth",
            "/orbbec/rear/rgb",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.Image: ...
    @overload
    def next(
        self,
        name: Literal["/imu/chassis/refined"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.Imu: ...
    @overload
    def next(
        self,
        name: Literal[
            "/feedback/joint",
            "/feedback/joint_sim",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.JointState: ...
    @overload
    def next(
        self,
        name: Literal[
            "/laser_scan/front",
            "/laser_scan/rear",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.LaserScan: ...
    @overload
    def next(
        self,
        name: Literal["/feedback/odom"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.Odometry: ...
    @overload
    def next(
        self,
        name: Literal["/feedback/omni_chassis_motors"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.OmniChassis: ...
    @overload
    def next(
        self,
        name: Literal["/feedback/chassis_pose"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.PoseStamped: ...
    @overload
    def next(
        self,
        name: Literal[
            "/feedback/robot_server_state",
            "/feedback/robot_server_state_sim",
        ],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.RobotServerState: ...
    @overload
    def next(
        self,
        name: Literal["/camera/kfc_calib_data"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.String: ...
    @overload
    def next(
        self,
        name: Literal["/supervisor/system_status"],
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> _S.SystemStatus: ...
    @overload
    def next(
        self,
        name: str,
        timeout: float = 5.0,
        where: Callable[[Any], bool] | None = None,
    ) -> Any: ...
    # --- end of next's typed overloads ---
    def next(
        self, name: str, timeout: float = 5.0, where: Callable[[Any], bool] | None = None
    ) -> Any:
        """The next message on a topic (that satisfies ``where``): subscribe, wait, leave."""
        with self.subscribe(name, keep=10) as s:
            return s.wait(timeout, where)

    def stream(self, name: str, keep: int = 100) -> Iterator[Any]:
        """Messages of a topic as they arrive, for a ``for`` loop (the oldest are dropped
        if not consumed); leaving the loop unsubscribes."""
        with self.subscribe(name, keep=keep) as s:
            yield from s

    def events(self, callback: Callable[[Event], None] | None = None) -> Subscription:
        """Records of ``_gateway/events``: why a topic command was refused."""
        s = Subscription(callback)
        s.sub = self.node.subscribe("_gateway/events", Event, s._on)
        return s

    def publish(self, name: str, msg: Any) -> None:
        """Send a command; it is checked here first, so a bad one raises a PayloadError
        (a ValueError); GatewayLost at once while the gateway is away."""
        served, e = self.resolve(name)
        if e.kind != "sub":
            raise ValueError(f"{name} is a {e.kind}, not a command topic")
        msg = self._as(message_type(e), msg)
        self.connection.check()
        with self._lock:
            pub = self._publishers.get(served)
            if pub is None:
                pub = self._publishers[served] = self.node.publisher(served, "command")
        pub.put(msg)

    # --- services and actions ---------------------------------------------------------

    def _ask(self, what: str, timeout: float, fn: Callable[[float], T]) -> T:
        """Run one request under the connection policy (see :mod:`.connection`)."""
        deadline = time.monotonic() + timeout
        conn = self.connection
        conn.wait_connected(timeout)
        epoch = conn.epoch
        try:
            return fn(max(0.01, deadline - time.monotonic()))
        except Timeout:
            # No reply: a gateway that is there and slow, or one going away (its token's
            # end may come a moment after the query's).
            if conn.alive() and conn.epoch == epoch:
                conn.wait_change(epoch, min(deadline, time.monotonic() + 0.5))
                if conn.alive() and conn.epoch == epoch:
                    raise
            conn.wait_change(epoch, deadline)  # the timeout runs out, or it is back
            raise GatewayLost(
                "lost", f"{what}: the gateway went away during the call; its outcome is unknown"
            ) from None

    # --- call's typed overloads: `python -m gateway.client.typed` writes them ---
    @overload
    def call(
        self,
        name: Literal["/map_manager/remove_map"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.DeleteMap_Response: ...
    @overload
    def call(
        self,
        name: Literal["/save_charging_pose"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.Empty_Response: ...
    @overload
    def call(
        self,
        name: Literal["/map_manager/get_current_map_info"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.GetMapInfo_Response: ...
    @overload
    def call(
        self,
        name: Literal["/map_manager/get_map_list"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.GetMapList_Response: ...
    @overload
    def call(
        self,
        name: Literal[
            "/map_manager/get_map_folder",
            "/map_manager/get_map_name",
        ],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.GetString_Response: ...
    @overload
    def call(
        self,
        name: Literal["/map_manager/load_map"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.LoadMap_Response: ...
    @overload
    def call(
        self,
        name: Literal["/mapping_node/set_map_name"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.SetMapName_Response: ...
    @overload
    def call(
        self,
        name: Literal["/localization_node/relocalization"],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.SetPose_Response: ...
    @overload
    def call(
        self,
        name: Literal[
            "/control/set_property",
            "/control/set_property_sim",
        ],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.SetProperty_Response: ...
    @overload
    def call(
        self,
        name: Literal[
            "/localization_node/reset_localization",
            "/localization_node/start_localization",
            "/localization_node/stop_localization",
            "/mapping_node/finish_mapping",
            "/mapping_node/start_mapping",
        ],
        request: Any = None,
        timeout: float = 10.0,
    ) -> _S.Trigger_Response: ...
    @overload
    def call(
        self,
        name: str,
        request: Any = None,
        timeout: float = 10.0,
    ) -> Any: ...
    # --- end of call's typed overloads ---
    def call(self, name: str, request: Any = None, timeout: float = 10.0) -> Any:
        """Call a service; raises ServiceError (code, message, field) when it refuses."""
        served, e = self.resolve(name)
        if e.kind != "srv":
            raise ValueError(f"{name} is a {e.kind}, not a service")
        srv = SERVICES[e.type]
        req = self._as(srv.Request, request if request is not None else {})
        return self._ask(name, timeout, lambda t: self.node.call(served, srv, req, t))

    def send_goal(
        self,
        name: str,
        goal: Any,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float = 10.0,
    ) -> Goal:
        """Send an action goal and return its handle (:class:`Goal`); raises GoalRejected
        with the reason when refused."""
        served, e = self.resolve(name)
        if e.kind != "act":
            raise ValueError(f"{name} is a {e.kind}, not an action")
        act = ACTIONS[e.type]
        g = self._as(act.Goal, goal)
        with self._lock:
            client = self._actions.get(served)
            if client is None:
                client = self._actions[served] = ActionClient(
                    self.node, served, act, presence=self.connection
                )
        return Goal(self._ask(name, timeout, lambda t: client.send_goal(g, on_feedback, t)))

    def action(
        self,
        name: str,
        goal: Any,
        on_feedback: Callable[[Any], None] | None = None,
        timeout: float | None = None,
    ) -> GetResultResponse:
        """Send a goal and wait for its result; Ctrl-C while waiting cancels the goal."""
        with self.send_goal(name, goal, on_feedback) as g:
            return g.result(timeout)

    # --- the connection's hooks -------------------------------------------------------

    def _redeclare(self, info: GatewayInfo) -> None:
        """The gateway is back: follow it if it now serves other names."""
        old = self._served
        self._served = {e.plain_name: e.name for e in info.endpoints}
        if old == self._served:
            return  # Zenoh itself re-declares subscribers, publishers and queries
        with self._lock:
            self._publishers.clear()
            subs = list(self._subs)
        for s, name, type_ in subs:
            if s.sub is not None:
                s.sub.undeclare()
            try:
                served = self._topic(name)[0]
            except GatewayError:  # it no longer publishes that topic: wait on its name
                served = name
            self._declare(s, served, type_)

    def _end(self, error: GatewayError) -> None:
        with self._lock:
            clients = list(self._actions.values())
        for c in clients:
            c.fail_all(error)


def _unknown(name: str) -> UnknownName:
    pool = [*BY_NAME, *(t.name for t in GATEWAY_TOPICS)]
    near = difflib.get_close_matches(name, pool, n=2)
    hint = f"; did you mean {' or '.join(near)}?" if near else ""
    return UnknownName(
        "unknown_name",
        f"{name} is not an endpoint of the interface nor a topic of the gateway's own "
        f"(/map, /tf, _gateway/navigation, _sim/ground_truth, ...){hint} (see `rgw list`)",
    )


def connect(
    endpoint: str | Sequence[str] = DEFAULT_ENDPOINT,
    namespace: str = "",
    timeout: float = 10.0,
    encoding: Format = "msgpack",
    config_file: str | None = None,
    reconnect: bool = True,
    wait: float = 0.0,
    max_state_age: float = 0.5,
    stop_on_loss: bool = False,
) -> Robot:
    """Connect to a gateway and wait until it answers ``_gateway/info``.

    ``endpoint`` is a Zenoh locator (or several); ``encoding`` what this client sends;
    ``config_file`` a Zenoh configuration. A refused connection raises GatewayNotFound
    at once (``wait`` seconds keep trying, for a gateway that is starting); no answer
    within ``timeout`` seconds raises it too; another major contract version raises
    ContractMismatch. ``reconnect`` follows the gateway across restarts (see
    :mod:`.connection`); ``max_state_age`` bounds the age of ``robot.state`` (StaleState).

    ``stop_on_loss=True`` is a dead-man: when this client vanishes (killed, its network
    lost, or closed) the gateway brings the whole robot to a standstill within its
    limits (the base stops, every motion and stream ends, the queue is dropped) and
    says so on ``_gateway/events`` (code ``client_lost``). See docs/sdk.md.
    """
    eps = [endpoint] if isinstance(endpoint, str) else list(endpoint)
    node = open_node(eps, namespace, encoding, config_file, wait)
    try:
        info = query_info(node, timeout)
        check_contract(info)
    except Timeout:
        node.close()
        ns = f" in namespace {namespace!r}" if namespace else ""
        raise GatewayNotFound(
            "not_found",
            f"no robot-gateway answered on {', '.join(eps)}{ns} within {timeout:g} s; "
            "is `rgw sim` (or `rgw serve`) running there?",
        ) from None
    except BaseException:
        node.close()
        raise
    return Robot(
        node, info, reconnect=reconnect, max_state_age=max_state_age, stop_on_loss=stop_on_loss
    )
