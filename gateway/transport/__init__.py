"""The wire contract (WIRE.md) on Zenoh: codec, keys, topics, services, actions."""

from .action_client import ActionClient, ClientGoal
from .action_server import ActionServer
from .codec import CODEC, JSON, MSGPACK, Codec, Format, PayloadError, format_of
from .config import DEFAULT_ENDPOINT, make_config, open_session
from .errors import GatewayError, GoalRejected, ServiceError, Timeout
from .keys import action_key, gateway_key, key_of
from .node import QOS, Node, Publisher
from .server_goal import ServerGoal

__all__ = [
    "CODEC",
    "DEFAULT_ENDPOINT",
    "JSON",
    "MSGPACK",
    "QOS",
    "ActionClient",
    "ActionServer",
    "ClientGoal",
    "Codec",
    "Format",
    "GatewayError",
    "GoalRejected",
    "Node",
    "PayloadError",
    "Publisher",
    "ServerGoal",
    "ServiceError",
    "Timeout",
    "action_key",
    "format_of",
    "gateway_key",
    "key_of",
    "make_config",
    "open_session",
]
