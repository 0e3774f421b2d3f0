"""``rgw``: argparse wiring only. Each concern lives in its own module, which adds its
commands with ``register(sub)`` (see ``cli/common.py``); add a new module to ``MODULES``.

The exit status of every command is one of ``cli/exitcodes.py`` (listed in ``--help``).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

# One module a line, so engineers adding commands do not collide.
from . import (
    act,
    action_cmd,
    catalog_cmds,
    check,
    client_cmds,
    completion,
    demo,
    doctor,
    fleet,
    nav,
    record,
    ros2_cmds,
    router,
    serve,
    teleop,
    top,
    urdf,
    view,
)
from .catalog_cmds import all_types as all_types  # used by the schema tests
from .exitcodes import (
    FAILED,
    NO_GATEWAY,
    OK,
    REJECTED,
    TIMEOUT,
    UNAVAILABLE,
    USAGE,
    CliError,
    epilog,
)
from .extras import MISSING_EXTRA, missing_extra

#: The modules that register subcommands, in the order ``--help`` lists them.
MODULES = (
    serve,
    catalog_cmds,
    client_cmds,
    action_cmd,
    ros2_cmds,
    doctor,
    check,
    fleet,
    router,
    top,
    teleop,
    record,
    demo,
    act,
    view,
    nav,
    urdf,
    completion,
)


#: Commands that run for long and log what they do, with time stamps.
SERVERS = frozenset({"serve", "sim", "ros2-bridge", "router"})


def rgw_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    from schemas.protocol import CONTRACT_VERSION

    try:
        v = version("robot-gateway")
    except PackageNotFoundError:
        v = "unknown"
    return f"rgw {v} (wire contract {CONTRACT_VERSION})"


class _Version(argparse.Action):
    """``--version``, worked out only when asked (importlib.metadata is slow to import)."""

    def __init__(self, option_strings: list[str], dest: str, **kw: object) -> None:
        super().__init__(
            option_strings, dest, nargs=0, help="print rgw's version and the wire contract's"
        )

    def __call__(self, parser: argparse.ArgumentParser, *args: object) -> None:
        print(rgw_version())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rgw",
        description="robot-gateway: the robot's V0.4.0 interface over Zenoh.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  rgw sim\n  rgw list\n  rgw echo /feedback/joint --hz\n"
        "run `rgw COMMAND --help` for each command's examples.\n\n" + epilog(),
    )
    p.add_argument("--version", action=_Version)
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for m in MODULES:
        m.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in SERVERS or args.verbose:
        logging.basicConfig(
            level=logging.DEBUG if args.verbose else logging.INFO,
            format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        )
    else:  # a client command: the SDK's warnings as plain lines ("the gateway went away")
        logging.basicConfig(level=logging.WARNING, format=f"rgw {args.command}: %(message)s")
    try:
        code: int = args.func(args)
        sys.stdout.flush()
        return code
    except CliError as e:
        print(said(args.command, e.message), file=sys.stderr)
        return e.code
    except BrokenPipeError:
        # The reader went away (`| head`): stop quietly, without a traceback at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return OK
    except KeyboardInterrupt:
        return 130
    except Exception as e:
        line = missing_extra(e)  # a module of an extra that is not installed
        if line is not None:
            print(f"rgw {args.command}: {line}", file=sys.stderr)
            return MISSING_EXTRA
        status = exit_status(e)
        if status is None:
            raise
        print(said(args.command, str(getattr(e, "message", None) or e)), file=sys.stderr)
        return status


def said(command: str, message: str) -> str:
    """``message`` with the command's prefix, once (a message that already has it, from
    deeper down, printed "rgw sim: rgw sim: ...")."""
    prefix = f"rgw {command}: "
    return message if message.startswith((prefix, "rgw: ")) else prefix + message


def exit_status(e: BaseException) -> int | None:
    """The exit status of an SDK error that reached the top (None: a bug, let it show)."""
    from gateway.client import (
        EndpointUnavailable,
        GatewayError,
        GoalRejected,
        PayloadError,
        ServiceError,
    )
    from gateway.transport.config import ConfigFileError

    from .client_cmds import error_code

    if isinstance(e, ConfigFileError):  # --zenoh-config: the message names the file
        return USAGE
    if isinstance(e, ServiceError):
        return error_code(e.code)
    if isinstance(e, GoalRejected):
        return REJECTED
    if isinstance(e, EndpointUnavailable):
        return UNAVAILABLE
    if isinstance(e, (PayloadError, ValueError)) and isinstance(e, GatewayError):
        return USAGE
    if isinstance(e, ConnectionError):  # GatewayNotFound, GatewayLost
        return NO_GATEWAY
    if isinstance(e, TimeoutError):
        return TIMEOUT
    if isinstance(e, GatewayError):
        return FAILED
    return None


if __name__ == "__main__":
    sys.exit(main())
