"""What the gateway tells its renderer process (MessagePack on the process's stdin)."""

from __future__ import annotations

from typing import Any

import msgspec

from gateway.robot.cameras import Rig
from gateway.transport.config import make_config


class Session(msgspec.Struct, frozen=True):
    """How the renderer joins the gateway's Zenoh network."""

    connect: list[str]
    config_file: str | None = None
    namespace: str = ""
    output_format: str = "msgpack"
    #: images through a Zenoh shared-memory pool when the session has shared memory on
    shared_memory: bool = True


class Settings(msgspec.Struct, frozen=True):
    xml: str
    rig: Rig
    shm: str
    nq: int
    nmocap: int
    session: Session
    speed: float = 1.0
    nice: int = 10


def zenoh_config(session: Session) -> Any:
    """A client session to the gateway, with the gateway's configuration file if any.

    That file is the gateway's: its TLS settings and its own user are the renderer's
    too (that user's role may publish the robot's topics), but its listeners are not (a
    client that listens would take the gateway's own port), nor is its access control
    (the gateway's session applies it to what the renderer sends)."""
    conf = make_config("client", connect=session.connect, config_file=session.config_file)
    if session.config_file:
        conf.insert_json5("listen/endpoints", "[]")
        conf.insert_json5("access_control/enabled", "false")
    return conf
