"""Zenoh configuration with the project's defaults: loopback, no multicast, no gossip.

Reaching another host is the user's explicit choice (``listen``, ``connect`` or a Zenoh
configuration file); the defaults never leave this machine.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Final, Literal

import zenoh

DEFAULT_ENDPOINT: Final = "tcp/127.0.0.1:7447"
Mode = Literal["peer", "client", "router"]


def make_config(
    mode: Mode = "peer",
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | None = None,
) -> zenoh.Config:
    """A Zenoh config, from ``config_file`` when given; multicast scouting and gossip are
    off unless that file turns them on."""
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    text = Path(config_file).read_text(encoding="utf-8") if config_file else ""
    # A file that says nothing about scouting still gets the safe defaults.
    if "multicast" not in text:
        conf.insert_json5("scouting/multicast/enabled", "false")
    if "gossip" not in text:
        conf.insert_json5("scouting/gossip/enabled", "false")
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return conf


def open_session(
    mode: Mode = "peer",
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | None = None,
) -> zenoh.Session:
    return zenoh.open(make_config(mode, listen, connect, config_file))
