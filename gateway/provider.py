"""The provider port: the narrow interface between the gateway and what it drives.

It lives in the gateway (the gateway serves it), and backends import it: the
dependency points one way, ``backends -> gateway``, never back.

A :class:`Provider` implements some endpoints of the catalog, by their plain ROS name
(the gateway maps sim twins and namespaces): it receives commands, answers services,
executes action goals and publishes through the :class:`Hub` it is given. A
:class:`Backend` is the provider that owns the robot (the MuJoCo simulation, or the
hardware) and the clock. The gateway never talks to Zenoh on a provider's behalf in any
other way, so a hardware backend plugs in beside the simulator unchanged.

>>> class Echo(Provider):
...     provides = frozenset({"/mapping_node/set_map_name"})
...     def call(self, name, request):
...         return SetMapName_Response(success=True, message=request.map_name)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol, TypeAlias

import msgspec

from schemas import CommandError, Time

if TYPE_CHECKING:
    from .robot.urdf import FrameTree


SimHandler: TypeAlias = Callable[[Any], msgspec.Struct]


class Unavailable(CommandError):
    """The endpoint exists in the interface but this provider cannot serve it now."""

    def __init__(self, rule: str) -> None:
        super().__init__("unavailable", rule)


class Hub(Protocol):
    """What a provider may do with the gateway: publish, report, read the clock."""

    def publish(self, name: str, msg: msgspec.Struct) -> None:
        """Publish ``msg`` on the catalog topic ``name`` (plain ROS name)."""

    def report(
        self, name: str, code: str, message: str, field: str = "", level: str = "error"
    ) -> None:
        """Record an event on ``_gateway/events`` about endpoint ``name``."""

    def now(self) -> Time:
        """The backend clock."""

    def watched(self, name: str) -> bool:
        """Whether any Zenoh subscriber matches topic ``name`` now (a backend that
        relays an expensive stream, a camera, asks for it only while someone watches)."""

    def wanted(self, name: str) -> bool:
        """Whether anything reads topic ``name`` now: a Zenoh subscriber (:meth:`watched`)
        or a reader in the gateway's own process (a :meth:`tap`, the frame tree's
        feedback). A backend that takes a topic from elsewhere only while it is needed
        (the ROS 2 backend's subscriptions) asks this, so the gateway's own readers keep
        being fed with no client there."""

    def tap(self, name: str, fn: Callable[[msgspec.Struct], None]) -> None:
        """Call ``fn(msg)`` with each message published on topic ``name``, in the
        publisher's thread (keep it short: queue the message and return); on a command
        topic (``/control/cmd_vel``), with each command a client sent that its provider
        accepted (a provider driving the robot itself is not seen)."""

    def publish_clock(self, t: Time) -> None:
        """Publish simulation time on ``/clock`` (a backend whose ``clock`` is ``"sim"``
        calls it as its time advances; a no-op under a wall clock)."""


class GoalHandle(Protocol):
    goal_id: str
    goal: Any

    @property
    def cancel_requested(self) -> bool: ...

    def wait_cancel(self, timeout: float) -> bool: ...

    def publish_feedback(self, feedback: msgspec.Struct) -> None: ...

    def canceled(self, result: msgspec.Struct) -> msgspec.Struct: ...

    def abort(self, result: msgspec.Struct) -> msgspec.Struct: ...


class Provider:
    """Implements the endpoints named in ``provides`` (plain ROS names).

    ``on_command`` gets decoded, checked topic commands; ``call`` answers a service
    request with its response; ``accept`` may refuse a goal before it is accepted
    (raise CommandError); ``execute`` runs an accepted goal and returns its result, or
    ends it with ``goal.canceled(result)`` / ``goal.abort(result)``. Raise
    :class:`CommandError` for input the provider refuses: the gateway turns it into a
    ``reply_err``, a rejected goal or an event that names the field and the rule.
    """

    provides: frozenset[str] = frozenset()
    #: topics outside the catalog that this provider publishes, as (name, qos) pairs
    extra_topics: tuple[tuple[str, str], ...] = ()

    def start(self, hub: Hub) -> None:
        self.hub = hub

    def available(self, name: str) -> bool:
        """Whether endpoint ``name`` can be used now (``_gateway/info``)."""
        return True

    def rates(self) -> Mapping[str, float]:
        """The nominal rates (Hz of the provider's clock) of the topics it publishes at
        a fixed rate, by catalog name (``_gateway/info``'s ``rate``); a topic left out is
        published on change, or its rate is not known. None by default."""
        return {}

    def closing(self) -> None:
        """The gateway is about to stop every provider (in reverse order of start): ask
        what ends slowly to begin ending now (a child process's exit), so that it runs
        beside the other providers' stops and not after them. Nothing by default."""

    def stop(self) -> None:
        pass

    def hold(self, why: str) -> None:
        """Bring what this provider moves to a safe standstill, within its limits, and
        end its motions and streams for ``why`` (a stop-on-loss client vanished: the
        whole robot holds). Called on Zenoh's thread: post the stop and return. Nothing to
        stop by default."""

    def on_command(self, name: str, msg: Any) -> None:
        raise Unavailable(f"{name} is not implemented by {type(self).__name__}")

    def call(self, name: str, request: Any) -> msgspec.Struct:
        raise Unavailable(f"{name} is not implemented by {type(self).__name__}")

    def accept(self, name: str, goal: Any) -> None:
        pass

    def execute(self, name: str, goal: GoalHandle) -> msgspec.Struct | None:
        raise Unavailable(f"{name} is not implemented by {type(self).__name__}")


class Backend(Provider):
    """The provider that owns the robot and the clock.

    ``clock`` is ``"sim"`` (stamps are simulation time, the gateway publishes ``clock``)
    or ``"wall"``.
    """

    name: str = "backend"
    clock: Literal["sim", "wall"] = "wall"
    #: what a relaying backend stands in front of, in words (``_gateway/info.upstream``)
    upstream: str = ""
    #: the ROS 2 domain and namespace a relaying backend is a node of (-1: none)
    ros_domain_id: int = -1
    ros_namespace: str = ""
    #: the tools on the wrists, ``left=hand,right=gripper`` (``_gateway/info``); "" unknown
    end_effectors: str = ""

    def now(self) -> Time:
        return Time.now()

    def sim_services(self) -> dict[str, tuple[type[msgspec.Struct], SimHandler]]:
        """Sim-only keys: ``name -> (request type, handler)``, served as ``_sim/NAME``
        (namespaced) by a gateway on a simulated clock; the handler returns the reply
        Struct or raises CommandError. None by default (hardware has none)."""
        return {}

    def frame_tree(self) -> FrameTree | None:
        """The robot's links, joints and frames, when it has them: the gateway then
        publishes ``tf`` and ``tf_static`` and serves the URDF (``gateway/tf.py``)."""
        return None

    def robot_description(self) -> str | None:
        """The robot's URDF as the robot itself gives it, for a backend without a
        :meth:`frame_tree` (the robot's own ``/robot_description``, say): the gateway
        serves it on ``_gateway/robot_description``; None while there is none yet."""
        return None

    def companions(self, state_dir: Path | None) -> list[Provider]:
        """Providers that come with this robot (the simulator's navigation stack, say),
        given the gateway's state directory."""
        return []

    def initial_startup_mode(self) -> int | None:
        """The start-up mode a state directory without one begins with (a system mode of
        the document), asked after :meth:`companions`; None: the supervisor's default
        (STANDBY). The supervisor owns the start-up mode and its file; a backend says
        what it wants here and never writes the file."""
        return None


class NullBackend(Backend):
    """No robot: every robot endpoint answers that it is unavailable, with its name.

    The gateway, its supervisor, its info and events work as usual, which is what tests
    of the transport and clients without a robot need.
    """

    name = "none"
    clock: Literal["sim", "wall"] = "wall"
