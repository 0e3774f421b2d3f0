"""Zenoh configuration with the project's defaults: loopback, no multicast, no gossip.

Reaching another host is the user's explicit choice (``listen``, ``connect`` or a Zenoh
configuration file); the defaults never leave this machine.

What decides each setting, strongest first:

1. an explicit argument (a command-line flag): ``mode``, ``listen``, ``connect``;
2. the configuration file, for everything it says (TLS, ``usrpwd``, access control,
   listeners, mode, scouting, limits): a file with only a ``tls/`` listener gives a
   gateway that listens on TLS only;
3. the project's defaults for what neither says: mode ``peer``, multicast scouting and
   gossip off, ``fallback_listen`` (the gateway's ``tcp/127.0.0.1:7447``), and
   ``max_message_size`` (the gateway's limit on what Zenoh reassembles).

The file is read with ``json5`` (or PyYAML for ``.yaml``/``.yml``), as Zenoh reads it,
only to learn which keys it sets; Zenoh itself loads it.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import zenoh

from .keys import DEFAULT_ENDPOINT as DEFAULT_ENDPOINT

Mode = Literal["peer", "client", "router"]


class ConfigFileError(ValueError):
    """A Zenoh configuration file that cannot be read; the message names the file."""


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The settings a Zenoh configuration file makes, as a nested dict."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ConfigFileError(f"{p}: {e.strerror or e}") from None
    try:
        if p.suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            import json5

            data = json5.loads(text)
    except Exception as e:  # both parsers raise their own types
        raise ConfigFileError(f"{p}: not a valid Zenoh configuration: {e}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigFileError(f"{p}: a Zenoh configuration is an object, got {type(data)}")
    return data


def setting(data: dict[str, Any], path: str) -> Any:
    """The value at ``a/b/c`` in ``data``, or None when the file does not set it."""
    node: Any = data
    for part in path.split("/"):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def make_config(
    mode: Mode | None = None,
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
    config_file: str | None = None,
    max_message_size: int | None = None,
    fallback_listen: Sequence[str] = (),
) -> zenoh.Config:
    """A Zenoh config: the arguments, then ``config_file``, then the safe defaults.

    ``listen`` and ``connect`` replace the file's endpoints when given (not None and not
    empty); ``fallback_listen`` is used only when neither they nor the file say where to
    listen.
    """
    data = read_config_file(config_file) if config_file else {}
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    if mode is not None or setting(data, "mode") is None:
        conf.insert_json5("mode", json.dumps(mode or "peer"))
    for key in ("scouting/multicast/enabled", "scouting/gossip/enabled"):
        if setting(data, key) is None:
            conf.insert_json5(key, "false")
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    elif setting(data, "listen/endpoints") is None and fallback_listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(fallback_listen)))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if max_message_size and setting(data, "transport/link/rx/max_message_size") is None:
        conf.insert_json5("transport/link/rx/max_message_size", str(int(max_message_size)))
    return conf


def listen_endpoints(conf: zenoh.Config) -> list[str]:
    """Where a session opened with ``conf`` listens (the mode's list when keyed by mode)."""
    return _endpoints(conf, "listen/endpoints")


def connect_endpoints(conf: zenoh.Config) -> list[str]:
    """Where a session opened with ``conf`` connects (the mode's list when keyed by mode)."""
    return _endpoints(conf, "connect/endpoints")


def _endpoints(conf: zenoh.Config, key: str) -> list[str]:
    eps = json.loads(conf.get_json(key)) or []
    if isinstance(eps, dict):
        mode = json.loads(conf.get_json("mode")) or "peer"
        eps = eps.get(mode, [])
    return [str(e) for e in eps]


def open_session(
    mode: Mode | None = None,
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
    config_file: str | None = None,
    max_message_size: int | None = None,
    fallback_listen: Sequence[str] = (),
) -> zenoh.Session:
    return zenoh.open(
        make_config(mode, listen, connect, config_file, max_message_size, fallback_listen)
    )
