"""``rgw fleet``: the robots on a Zenoh network, once or as they come and go.

One liveliness query (``**/_gateway/alive``) and one wildcard query
(``**/_gateway/info``) through the locator, a router or any gateway's listener: no
namespace needs to be known (:mod:`gateway.client.fleet`). ``--watch`` follows the
liveliness tokens, so a robot that leaves (closed, killed, its link cut) is reported
as soon as Zenoh drops it.

Exit status: 0 with at least one robot listed (``--watch``: until Ctrl-C), 6 when
nothing accepts the connection or no robot answered.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING, Any

from .common import Subparsers, command, locators, probe
from .exitcodes import NO_GATEWAY, OK, USAGE, CliError

if TYPE_CHECKING:
    from gateway.client.fleet import FleetEvent, FleetRobot

EXAMPLES = """
rgw fleet                                   # every robot behind the router on 127.0.0.1:7447
rgw fleet -e tcp/10.0.0.2:7447 --json | jq -r '.[].namespace'
rgw fleet --watch                           # robots as they come and go (Ctrl-C ends)
rgw fleet --watch --json                    # the same as JSON lines: {"event": "left", ...}
"""
#: the table's columns: heading, field of FleetRobot.as_dict()
COLUMNS = (
    ("NAMESPACE", "namespace"),
    ("BACKEND", "backend"),
    ("END EFFECTORS", "end_effectors"),
    ("MODE", "system_mode"),
    ("STATUS", "robot_status"),
    ("CONTRACT", "contract_version"),
    ("LOCATORS", "locators"),
    ("SEEN", "last_seen"),
)


def register(sub: Subparsers) -> None:
    f = command(sub, "fleet", "list the robots on the network, or watch them come and go", EXAMPLES)
    f.add_argument(
        "--connect",
        "-e",
        action="append",
        default=None,
        metavar="LOCATOR",
        help="a router (or any gateway) to ask through (default tcp/127.0.0.1:7447)",
    )
    f.add_argument(
        "--timeout",
        type=float,
        default=2.0,
        metavar="S",
        help="seconds to wait for the robots' answers (default 2; the list ends sooner "
        "when every robot has answered)",
    )
    f.add_argument("--zenoh-config", default=None, metavar="FILE")
    f.add_argument("--watch", "-w", action="store_true", help="print robots as they come and go")
    f.add_argument("--json", action="store_true", help="JSON (--watch: one event a line)")
    f.set_defaults(func=cmd_fleet)


def cmd_fleet(args: argparse.Namespace) -> int:
    if not args.timeout > 0:
        raise CliError(f"--timeout must be > 0 s, got {args.timeout:g}", USAGE)
    locs = locators(args)
    probe(locs, args.timeout)  # before Zenoh's import: nothing there is said at once
    if args.watch:
        return _watch(args, locs)
    from gateway.client.fleet import discover

    robots = discover(locs, args.timeout, config_file=args.zenoh_config)
    if args.json:
        print(json.dumps([r.as_dict() for r in robots]))
    elif robots:
        _table(robots)
    if not robots:
        print(
            f"rgw fleet: no robot answered through {', '.join(locs)} within {args.timeout:g} s",
            file=sys.stderr,
        )
        return NO_GATEWAY
    return OK


def _cell(key: str, value: Any, now: float) -> str:
    if key == "last_seen":
        return f"{max(0.0, now - value):.1f} s ago"
    if isinstance(value, list):
        return ", ".join(value) or "-"
    return str(value) if value not in ("", None) else "-"


def _table(robots: list[FleetRobot]) -> None:
    from rich.console import Console
    from rich.table import Table

    now = time.time()
    table = Table(box=None, pad_edge=False, show_edge=False)
    for heading, _ in COLUMNS:
        table.add_column(heading, no_wrap=True)
    for r in robots:
        d = r.as_dict()
        if not r.namespace:
            d["namespace"] = "(none)"
        table.add_row(*(_cell(key, d[key], now) for _, key in COLUMNS))
    console = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 200)
    console.print(table)
    console.print(f"{len(robots)} robot{'s' if len(robots) != 1 else ''}")


def _line(ev: FleetEvent) -> str:
    stamp = time.strftime("%H:%M:%S", time.localtime(ev.at))
    ns = ev.namespace or "(none)"
    if ev.kind == "left":
        return f"{stamp} - {ns} left"
    assert ev.robot is not None
    i = ev.robot.info
    sign = "+" if ev.kind == "joined" else "~"
    return (
        f"{stamp} {sign} {ns} {ev.kind}: backend {i.backend}, "
        f"{i.end_effectors or 'tools unknown'}, mode {i.system_mode or '-'}, "
        f"status {i.robot_status or '-'}, contract {i.contract_version}"
    )


def _watch(args: argparse.Namespace, locs: list[str]) -> int:
    from gateway.client.fleet import Fleet

    with Fleet(locs, timeout=args.timeout, config_file=args.zenoh_config) as fleet:
        for ev in fleet.events():
            if args.json:
                body = ev.robot.as_dict() if ev.robot is not None else {}
                body.update(event=ev.kind, namespace=ev.namespace, at=ev.at)
                print(json.dumps(body), flush=True)
            else:
                print(_line(ev), flush=True)
    return OK
