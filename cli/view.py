"""``rgw view``: a live Foxglove view of a gateway, without ROS."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from .common import Subparsers, client_options, command, connect
from .exitcodes import CANNOT_SERVE, OK, CliError
from .extras import require

EXAMPLES = """
rgw view                       # Foxglove: open ws://127.0.0.1:8765
rgw view --port 8766 -n replay # the view of a replay (rgw play)
"""


def register(sub: Subparsers) -> None:
    v = command(
        sub,
        "view",
        "serve a live Foxglove view (WebSocket) of the gateway: 3D, plots, scans, images, log",
        EXAMPLES,
    )
    v.add_argument("--host", default="127.0.0.1", help="address to serve on (default loopback)")
    v.add_argument("--port", type=int, default=8765, help="port (default 8765; 0: any free)")
    client_options(v)
    v.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    require("view")
    from gateway.view import FoxgloveView

    if not 0 <= args.port <= 65535:
        raise CliError(f"--port must be in [0, 65535], got {args.port}")
    with connect(args) as robot:
        try:
            view = FoxgloveView(robot.node.session, robot.info, host=args.host, port=args.port)
        except Exception as e:  # the port is taken, or the address is not ours
            raise CliError(f"cannot serve on {args.host}:{args.port}: {e}", CANNOT_SERVE) from None
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        print(
            f"Foxglove view of {robot.info.backend} on ws://{args.host}:{view.port} "
            "(Foxglove: Open connection, Foxglove WebSocket; Ctrl-C stops)",
            file=sys.stderr,
            flush=True,
        )
        try:
            stop.wait()
        finally:
            view.close()
    return OK
