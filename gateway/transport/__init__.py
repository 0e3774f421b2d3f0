"""The wire contract (docs/wire.md) on Zenoh: codec, keys, topics, services, actions.

The names below load their module on first use (PEP 562), so importing one light
submodule (``gateway.transport.keys``, say, for ``DEFAULT_ENDPOINT``) does not import
Zenoh and the whole transport: the CLI's start-up pays only for what a command uses.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .action_client import ActionClient, ClientGoal
    from .action_server import ActionServer
    from .codec import CODEC, JSON, MSGPACK, Codec, Format, PayloadError, format_of
    from .config import make_config, open_session
    from .errors import GatewayError, GoalRejected, ServiceError, Timeout
    from .keys import DEFAULT_ENDPOINT, action_key, gateway_key, key_of
    from .node import QOS, Node, Publisher
    from .server_goal import ServerGoal

#: each public name, by the submodule that defines it
_WHERE = {
    "ActionClient": "action_client",
    "ClientGoal": "action_client",
    "ActionServer": "action_server",
    "CODEC": "codec",
    "JSON": "codec",
    "MSGPACK": "codec",
    "Codec": "codec",
    "Format": "codec",
    "PayloadError": "codec",
    "format_of": "codec",
    "make_config": "config",
    "open_session": "config",
    "GatewayError": "errors",
    "GoalRejected": "errors",
    "ServiceError": "errors",
    "Timeout": "errors",
    "DEFAULT_ENDPOINT": "keys",
    "action_key": "keys",
    "gateway_key": "keys",
    "key_of": "keys",
    "QOS": "node",
    "Node": "node",
    "Publisher": "node",
    "ServerGoal": "server_goal",
}


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{where}", __name__), name)
    globals()[name] = value
    return value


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
