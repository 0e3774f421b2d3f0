"""What every ``rgw`` command shares: how a subcommand is declared, the client options,
and the connection to a gateway (fast and plain when nothing listens).

A module adds its commands with ``register(sub)``: ``command(sub, NAME, HELP, EXAMPLES)``
gives the subparser (with an "examples:" epilog) and ``p.set_defaults(func=...)`` the
function, which takes the parsed arguments and returns an exit status (``exitcodes``).
"""

from __future__ import annotations

import argparse
import socket
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Final

from gateway.transport.keys import DEFAULT_ENDPOINT

from .exitcodes import NO_GATEWAY, USAGE, CliError

if TYPE_CHECKING:
    from gateway.client import Robot

    Subparsers = argparse._SubParsersAction[argparse.ArgumentParser]
else:
    Subparsers = Any

__all__ = [
    "DEFAULT_ENDPOINT",
    "DEFAULT_TIMEOUT",
    "Subparsers",
    "client_options",
    "command",
    "connect",
    "locators",
]

#: Seconds a client command waits for the gateway and for each reply, unless --timeout.
DEFAULT_TIMEOUT: Final = 10.0
Handler = Callable[[argparse.Namespace], int]
PROTOCOLS: Final = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe")


def command(sub: Subparsers, name: str, help_: str, examples: str) -> argparse.ArgumentParser:
    """A subcommand with ``examples`` (one per line) in its ``--help``."""
    return sub.add_parser(
        name,
        help=help_,
        description=help_,
        epilog="examples:\n  " + examples.strip("\n").replace("\n", "\n  "),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def client_options(c: argparse.ArgumentParser, timeout_help: str = "") -> None:
    c.add_argument(
        "--connect",
        "-e",
        action="append",
        default=None,
        metavar="LOCATOR",
        help=f"gateway locator, tcp/HOST:PORT or HOST:PORT (default {DEFAULT_ENDPOINT})",
    )
    c.add_argument("--namespace", "-n", default="", help="robot namespace")
    c.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="S",
        help=timeout_help
        or f"seconds to wait for the gateway and each reply (default {DEFAULT_TIMEOUT:g})",
    )
    c.add_argument("--zenoh-config", default=None, metavar="FILE")


def locator(text: str) -> str:
    """A Zenoh locator; ``host:port`` is taken as ``tcp/host:port``."""
    t = text.strip()
    if "/" not in t:
        host, sep, port = t.rpartition(":")
        if not sep or not host or not port.isdigit():
            raise CliError(
                f"{text!r} is not a locator; write tcp/HOST:PORT (e.g. {DEFAULT_ENDPOINT})",
                USAGE,
            )
        return f"tcp/{t}"
    proto = t.split("/", 1)[0]
    if proto not in PROTOCOLS:
        raise CliError(
            f"{text!r}: unknown protocol {proto!r}; write tcp/HOST:PORT (e.g. {DEFAULT_ENDPOINT})",
            USAGE,
        )
    return t


def locators(args: argparse.Namespace) -> list[str]:
    """``--connect``, else the ``--zenoh-config`` file's connect endpoints, else the
    default: what the file says wins unless a flag says otherwise."""
    given = getattr(args, "connect", None)
    if given:
        return [locator(x) for x in given]
    from_file = file_endpoints(getattr(args, "zenoh_config", None), "connect")
    return from_file or [DEFAULT_ENDPOINT]


def file_endpoints(config_file: str | None, which: str) -> list[str]:
    """The ``listen`` or ``connect`` endpoints a Zenoh configuration file sets (for the
    mode it sets, when they are keyed by mode); USAGE when the file cannot be read."""
    if not config_file:
        return []
    from gateway.transport.config import ConfigFileError, read_config_file, setting

    try:
        data = read_config_file(config_file)
    except ConfigFileError as e:
        raise CliError(f"--zenoh-config {e}", USAGE) from None
    eps = setting(data, f"{which}/endpoints")
    if isinstance(eps, dict):
        eps = eps.get(data.get("mode") or "peer")
    return [str(e) for e in eps] if isinstance(eps, list) else []


def listen_of_file(config_file: str | None) -> list[str]:
    """Where a server listens without ``--listen``: the file's endpoints, none at all
    when the file says so (``listen: {endpoints: []}``: a robot behind NAT that only
    connects out to a router), else the default."""
    eps = file_endpoints(config_file, "listen")
    if eps or not config_file:
        return eps or [DEFAULT_ENDPOINT]
    from gateway.transport.config import read_config_file, setting

    return (
        []
        if setting(read_config_file(config_file), "listen/endpoints") == []
        else [DEFAULT_ENDPOINT]
    )


def _host_port(loc: str) -> tuple[str, int] | None:
    proto, _, addr = loc.partition("/")
    if proto != "tcp":
        return None
    addr = addr.split("#", 1)[0].split("?", 1)[0]
    host, _, port = addr.rpartition(":")
    try:
        return host.strip("[]"), int(port)
    except ValueError:
        raise CliError(f"{loc!r}: the port must be a number", USAGE) from None


def probe(locs: list[str], timeout: float) -> None:
    """Fail in well under a second when no TCP locator accepts a connection.

    Zenoh retries a refused connection until its own timeout and then reports it with a
    source path; a plain TCP connect tells "nothing listens there" at once.
    """
    reasons = []
    for loc in locs:
        hp = _host_port(loc)
        if hp is None:
            return  # another protocol: let Zenoh try it
        try:
            with socket.create_connection(hp, timeout=min(1.0, timeout)):
                return
        except ConnectionRefusedError:
            reasons.append(f"nothing listens on {loc} (connection refused)")
        except TimeoutError:
            reasons.append(f"{loc} does not answer (no TCP connection within 1 s)")
        except OSError as e:
            reasons.append(f"cannot reach {loc} ({e.strerror or e})")
    raise CliError(
        "; ".join(reasons) + ". Start the simulated robot with `rgw sim` (or a gateway "
        "with `rgw serve`), or point --connect at one",
        NO_GATEWAY,
    )


def timeout_of(args: argparse.Namespace) -> float:
    t = getattr(args, "timeout", None)
    return DEFAULT_TIMEOUT if t is None else float(t)


def connect(args: argparse.Namespace, stop_on_loss: bool = False) -> Robot:
    """The SDK's connection, after a fast probe; failures are one plain line.
    ``stop_on_loss``: the dead-man (the robot holds if this process vanishes)."""
    locs = locators(args)
    timeout = timeout_of(args)
    t0 = time.monotonic()
    probe(locs, timeout)  # before the SDK's imports (Zenoh, numpy): a refusal stays fast
    from gateway.client import ContractMismatch, GatewayNotFound
    from gateway.client import connect as sdk_connect

    try:
        return sdk_connect(
            locs,
            namespace=args.namespace,
            timeout=max(0.5, timeout - (time.monotonic() - t0)),
            config_file=args.zenoh_config,
            stop_on_loss=stop_on_loss,
        )
    except ContractMismatch as e:
        raise CliError(f"{e.message}; use an rgw of the gateway's version", NO_GATEWAY) from None
    except GatewayNotFound:
        ns = f" in namespace {args.namespace!r}" if args.namespace else ""
        raise CliError(
            f"something listens on {', '.join(locs)} but no robot-gateway answered{ns} "
            f"within {timeout:g} s; is it `rgw sim` (or `rgw serve`)? check --namespace",
            NO_GATEWAY,
        ) from None


def plain(err: BaseException) -> str:
    """An error's text without Zenoh's Rust source locations (`` at /root/...rs:61.``)."""
    import re

    text = re.sub(r"\s*at /\S+?\.rs:\d+\.?", "", str(err))
    return re.sub(r"\s+\]", "]", text).strip()
