"""What can be recorded from a gateway: its topics as MCAP channels, with JSON Schemas.

A channel is one Zenoh key the gateway (or its clients) ``put``s on: every topic the
robot publishes, every command topic, each action's ``_action/feedback`` and
``_action/status``, ``clock`` and ``_gateway/events``. Services are queries, not
streams, and are not recorded. Channel topics are the ROS names (``/feedback/joint_sim``,
``/control/move_robot_sim/_action/feedback``), as ``ros2 bag`` names them, so a file
reads the same in Foxglove as a ROS bag of the robot would.

Schemas are JSON Schema (``jsonschema``) made from the same Structs the gateway checks
messages with (what ``rgw schema`` prints), with references inlined; messages are JSON.
Foxglove reads that pair natively, any language reads it without ROS, and every type
has one, the gateway's own wire types included (events, action feedback), which ROS 2
``.msg`` definitions would only give once the interface packages are built.
"""

from __future__ import annotations

import difflib
import fnmatch
import json
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import msgspec

from schemas import (
    ACTIONS,
    BY_NAME,
    MESSAGES,
    Clock,
    Event,
    GatewayInfo,
    GoalStatusArray,
    String,
    TFMessage,
    message_type,
)

Kind = Literal["pub", "sub", "feedback", "status", "clock", "events", "tf", "description"]

#: Channels that only a user may ask for (many megabytes a second).
HEAVY_QOS: Final = frozenset({"image"})

CLOCK_TOPIC: Final = "/clock"
TF_TOPICS: Final = ("/tf", "/tf_static")
EVENTS_TOPIC: Final = "/_gateway/events"


class UnknownName(ValueError):
    """A name to record that the gateway does not serve as a topic."""

    def __init__(self, name: str, why: str, suggestions: list[str]) -> None:
        hint = f"; did you mean {' or '.join(repr(s) for s in suggestions)}?" if suggestions else ""
        super().__init__(f"{name!r} {why}{hint}")
        self.name = name
        self.suggestions = suggestions


@dataclass(frozen=True)
class ChannelSpec:
    """One recordable stream: its MCAP topic, its key (without namespace), the Struct its
    messages decode as, and the JSON Schema under ``schema_name``."""

    topic: str
    key: str
    kind: Kind
    schema_name: str
    struct: type[msgspec.Struct]
    plain_name: str = ""
    qos: str = "state"
    schema_struct: type[msgspec.Struct] | None = field(default=None, compare=False)

    @property
    def is_command(self) -> bool:
        return self.kind == "sub"

    def metadata(self) -> dict[str, str]:
        return {"key": self.key, "kind": self.kind, "plain_name": self.plain_name, "qos": self.qos}

    def schema(self) -> bytes:
        return json.dumps(inline_schema(self.schema_struct or self.struct)).encode()


#: the URDF, from ``_gateway/robot_description``: one message at the start of a recording
DESCRIPTION: Final = ChannelSpec(
    "/robot_description",
    "_gateway/robot_description",
    "description",
    "std_msgs/msg/String",
    String,
)


def inline_schema(t: type[msgspec.Struct]) -> dict[str, Any]:
    """msgspec's JSON Schema of ``t`` with every ``$ref`` replaced by its definition (the
    types here are not recursive), so that readers that ignore ``$defs`` see it whole."""
    s: dict[str, Any] = msgspec.json.schema(t)
    defs = s.pop("$defs", {})

    def walk(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref")
            if isinstance(ref, str) and ref.startswith("#/$defs/"):
                return walk(defs[ref.removeprefix("#/$defs/")])
            return {k: walk(v) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    out: dict[str, Any] = walk(s)
    return out


_FEEDBACK: dict[str, type[msgspec.Struct]] = {}


def feedback_struct(action_type: str) -> type[msgspec.Struct]:
    """``{goal_id, feedback}`` with the action's Feedback typed (``X_FeedbackMessage``)."""
    t = _FEEDBACK.get(action_type)
    if t is None:
        fb = ACTIONS[action_type].Feedback
        t = msgspec.defstruct(
            f"{fb.__name__}Message",
            [("goal_id", str, ""), ("feedback", fb | None, None)],
            kw_only=True,
        )
        _FEEDBACK[action_type] = t
    return t


def available(info: GatewayInfo) -> dict[str, ChannelSpec]:
    """Every channel the gateway of ``info`` can put on, by topic."""
    out: dict[str, ChannelSpec] = {}
    for ep in info.endpoints:
        e = BY_NAME.get(ep.plain_name) or BY_NAME.get(ep.name)
        if e is None:
            continue
        key = ep.name.lstrip("/")
        if e.kind in ("pub", "sub"):
            out[ep.name] = ChannelSpec(
                topic=ep.name,
                key=key,
                kind=e.kind,
                schema_name=e.type,
                struct=message_type(e),
                plain_name=e.name,
                qos=e.qos,
                schema_struct=MESSAGES.get(e.type),
            )
        elif e.kind == "act":
            pkg, _, name = e.type.partition("/action/")
            fb = ChannelSpec(
                topic=f"{ep.name}/_action/feedback",
                key=f"{key}/_action/feedback",
                kind="feedback",
                schema_name=f"{pkg}/action/{name}_FeedbackMessage",
                struct=feedback_struct(e.type),
                plain_name=e.name,
            )
            st = ChannelSpec(
                topic=f"{ep.name}/_action/status",
                key=f"{key}/_action/status",
                kind="status",
                schema_name="action_msgs/msg/GoalStatusArray",
                struct=GoalStatusArray,
                plain_name=e.name,
            )
            out[fb.topic], out[st.topic] = fb, st
    if info.clock == "sim":
        out[CLOCK_TOPIC] = ChannelSpec(
            CLOCK_TOPIC, "clock", "clock", "rosgraph_msgs/msg/Clock", Clock, plain_name="/clock"
        )
    out[EVENTS_TOPIC] = ChannelSpec(
        EVENTS_TOPIC, "_gateway/events", "events", "robot_gateway/msg/Event", Event
    )
    for t in TF_TOPICS:  # the frame tree (a channel is written only once it has messages)
        out[t] = ChannelSpec(t, t.lstrip("/"), "tf", "tf2_msgs/msg/TFMessage", TFMessage)
    return out


def _normal(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def select(info: GatewayInfo, names: list[str]) -> list[ChannelSpec]:
    """The channels that ``names`` ask for; none: every channel but the cameras.

    A name is a topic (plain name or sim twin, with or without the leading slash), an
    action (its feedback and status), ``/clock``, ``_gateway/events``, or a shell-style
    pattern (``/feedback/*``). Anything else raises :class:`UnknownName` with the
    nearest names.
    """
    chans = available(info)
    if not names:
        return [c for c in chans.values() if c.qos not in HEAVY_QOS]
    served = {e.plain_name: e.name for e in info.endpoints}
    picked: dict[str, ChannelSpec] = {}
    for raw in names:
        n = _normal(raw.strip())
        if any(ch in n for ch in "*?["):
            hits = [c for t, c in chans.items() if fnmatch.fnmatchcase(t, n)]
            if not hits:
                raise UnknownName(raw, "matches no topic of this gateway", _near(n, chans))
            picked.update((c.topic, c) for c in hits)
            continue
        if n in chans:
            picked[n] = chans[n]
            continue
        e = BY_NAME.get(n)
        if e is None:
            raise UnknownName(raw, "is not a topic or action of this gateway", _near(n, chans))
        if e.kind == "srv":
            raise UnknownName(
                raw, "is a service: services are queries, not streams, and are not recorded", []
            )
        target = served.get(e.name, n)
        hits = [c for c in chans.values() if c.topic == target or c.plain_name == e.name]
        if not hits:
            raise UnknownName(raw, "is not served by this gateway", _near(n, chans))
        picked.update((c.topic, c) for c in hits)
    return list(picked.values())


def _near(name: str, chans: dict[str, ChannelSpec]) -> list[str]:
    pool = set(chans) | set(BY_NAME)
    return difflib.get_close_matches(name, sorted(pool), n=3, cutoff=0.6)
