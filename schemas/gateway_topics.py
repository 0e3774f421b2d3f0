"""The topics a gateway puts on beyond the document's endpoints (docs/wire.md, "Keys").

The map, the frame tree, the navigation's status and path, the gateway's events, the
simulator's clock and its truth are no endpoint of the interface (they are not in the
catalog), yet a user watches them as any topic: ``rgw echo /map``, ``robot.subscribe(
"_gateway/navigation")``, ``rgw view``. Each has one name here (the ROS name for those
ROS has, ``/map``, ``/tf``; the key itself for the gateway's own, ``_gateway/...`` and
``_sim/...``) and one type. Which of them a gateway publishes is in
``_gateway/info.topics`` (since 1.21).
"""

from __future__ import annotations

from typing import Final

import msgspec

__all__ = ["GATEWAY_TOPICS", "GatewayTopic", "gateway_topic", "gateway_topic_name"]


class GatewayTopic(msgspec.Struct, frozen=True):
    """A topic of the gateway's own: its name, its ROS type (a key of ``MESSAGES``), the
    contract version that listed it, and what it carries, in words."""

    name: str
    type: str
    since: str
    summary: str


#: Every topic a gateway may publish that is not an endpoint of the document.
GATEWAY_TOPICS: Final = (
    GatewayTopic(
        "/map",
        "nav_msgs/msg/OccupancyGrid",
        "1.21",
        "the loaded map, or the one being built (-1 unknown, 0 free, 100 occupied); "
        "on change and once a second",
    ),
    GatewayTopic("/tf", "tf2_msgs/msg/TFMessage", "1.21", "the moving frames"),
    GatewayTopic("/tf_static", "tf2_msgs/msg/TFMessage", "1.21", "the fixed frames"),
    GatewayTopic("/clock", "rosgraph_msgs/msg/Clock", "1.21", "the simulator's clock"),
    GatewayTopic(
        "_gateway/events",
        "robot_gateway/msg/Event",
        "1.21",
        "refused commands and what became of goals",
    ),
    GatewayTopic(
        "_gateway/navigation",
        "robot_gateway/msg/NavigationStatus",
        "1.21",
        "the newest base goal's state, 5 Hz while it runs and on every change",
    ),
    GatewayTopic(
        "_gateway/navigation/path",
        "nav_msgs/msg/Path",
        "1.21",
        "the planned path in map, when it changes",
    ),
    GatewayTopic(
        "_sim/ground_truth",
        "geometry_msgs/msg/PoseStamped",
        "1.21",
        "sim only: the base's true pose in world, 50 Hz",
    ),
    GatewayTopic(
        "_sim/charging",
        "robot_gateway/msg/SimCharging",
        "1.21",
        "sim only: whether the charging contacts touch the dock's, 10 Hz",
    ),
)

_BY_NAME: Final = {t.name: t for t in GATEWAY_TOPICS}


def gateway_topic_name(name: str) -> str:
    """``name`` as :data:`GATEWAY_TOPICS` spells it: ``map`` and ``/map`` are ``/map``,
    ``/_gateway/navigation`` is ``_gateway/navigation`` (a key that starts with ``_``
    is the gateway's own and has no ROS name)."""
    n = name.strip().lstrip("/")
    return n if n.startswith("_") else "/" + n


def gateway_topic(name: str) -> GatewayTopic | None:
    """The gateway topic ``name`` (with or without its leading slash), None if none."""
    return _BY_NAME.get(gateway_topic_name(name))
