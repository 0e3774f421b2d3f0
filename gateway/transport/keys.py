"""ROS names to Zenoh keys (docs/wire.md): drop the leading slash, prefix the namespace.

The layout is zenoh-bridge-ros2dds's: a topic or service ``/a/b`` is ``a/b``, an
action ``/a/b`` has ``a/b/_action/{send_goal,cancel_goal,get_result,feedback,status}``.
"""

from __future__ import annotations

import re
from typing import Final

#: where a gateway listens and a client connects unless told otherwise
DEFAULT_ENDPOINT: Final = "tcp/127.0.0.1:7447"

_NS_RE: Final = re.compile(r"[A-Za-z0-9_]+(/[A-Za-z0-9_]+)*")

ACTION_PARTS: Final = ("send_goal", "cancel_goal", "get_result", "feedback", "status")


def check_namespace(namespace: str) -> str:
    """A namespace is empty or slash-separated words of letters, digits and underscore."""
    ns = namespace.strip("/")
    if ns and not _NS_RE.fullmatch(ns):
        raise ValueError(f"namespace {namespace!r}: use letters, digits, underscore and '/'")
    return ns


def key_of(name: str, namespace: str = "") -> str:
    """``/feedback/joint`` in namespace ``r1`` is ``r1/feedback/joint``."""
    base = name.lstrip("/")
    ns = namespace.strip("/")
    return f"{ns}/{base}" if ns else base


def action_key(name: str, part: str, namespace: str = "") -> str:
    if part not in ACTION_PARTS:
        raise ValueError(f"action key part {part!r} is not one of {ACTION_PARTS}")
    return f"{key_of(name, namespace)}/_action/{part}"


#: The last chunk of a client's dead-man token, ``_client/<id>/stop_on_loss``.
STOP_ON_LOSS: Final = "stop_on_loss"


def client_token(client_id: str, namespace: str = "") -> str:
    """The liveliness token of a client that asked for its motions to stop when it
    vanishes (``connect(..., stop_on_loss=True)``); ``*`` for every such client."""
    return key_of(f"_client/{client_id}/{STOP_ON_LOSS}", namespace)


def gateway_key(part: str, namespace: str = "") -> str:
    """``_gateway/info``, ``_gateway/alive``, ``_gateway/events``, namespaced."""
    return key_of(f"_gateway/{part}", namespace)
