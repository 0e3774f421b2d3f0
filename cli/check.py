"""``rgw check``: the conformance suite against a running gateway (``gateway.check``).

Read-only checks by default; ``--allow-motion`` adds small, slow, reversible moves of
each part and ``--allow-base`` a short slow drive and back. One row per check, a rich
table (``--json`` the same as JSON), ``--junit FILE`` for CI.

Exit status: 0 when no selected check failed (skipped ones included), 1 (``FAILED``)
when one failed, 2 (``USAGE``) when ``--only``/``--skip`` select nothing or ``--rate`` is
malformed, 6 (``NO_GATEWAY``) when no gateway answers.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING

from .common import Subparsers, client_options, command, connect, locators, timeout_of
from .exitcodes import FAILED, OK, USAGE, CliError

if TYPE_CHECKING:
    from gateway.check import Outcome

EXAMPLES = """
rgw check                                   # read-only: nothing moves
rgw check --allow-motion                    # + small moves of arms, torso, neck, waist, hands
rgw check --allow-motion --allow-base       # + a 10 cm drive and back, the cmd_vel watchdog
rgw check --only 'joints.*' --only gateway  # some domains (a glob, or a domain name)
rgw check --skip 'rates.*' --junit check.xml
rgw check -e 192.168.1.20:7447 -n r1 --json | jq '.checks[] | select(.status == "fail")'
rgw check --list                            # the checks, no gateway needed

exit status: 0 no check failed (skipped ones included), 1 a check failed,
2 --only/--skip select nothing or --rate is malformed, 6 no gateway (docs/check.md)
"""


def register(sub: Subparsers) -> None:
    c = command(
        sub,
        "check",
        "the conformance suite: does the gateway behave as the document says",
        EXAMPLES,
    )
    c.add_argument(
        "--allow-motion",
        action="store_true",
        help="also move each arm, the torso, neck, waist and the fitted hands or grippers "
        "a little (0.05 rad, 2 cm, 10 %%), each back to where it started; StopMove; "
        "set_property round trips (SpeedRatio and the tool frames end at their start-up "
        "values 1.0 and identity)",
    )
    c.add_argument(
        "--allow-base",
        action="store_true",
        help="also drive the base 10 cm forward and back at 0.1 m/s, and let its cmd_vel "
        "watchdog stop it (about 5 cm): leave 0.5 m clear around it",
    )
    c.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="PATTERN",
        help="run only these checks: a glob on the name ('wholebody.refuse_*') or a domain "
        "('joints'); repeatable",
    )
    c.add_argument(
        "--skip",
        action="append",
        default=[],
        metavar="PATTERN",
        help="leave these checks out (as --only); repeatable",
    )
    c.add_argument("--json", action="store_true", help="the report as JSON")
    c.add_argument("--junit", metavar="FILE", help="also write the report as JUnit XML")
    c.add_argument(
        "--duration",
        type=float,
        default=2.0,
        metavar="S",
        help="seconds of robot time each topic is sampled for rates and ranges (default 2)",
    )
    c.add_argument(
        "--rate",
        action="append",
        default=[],
        metavar="NAME=HZ",
        help="a topic's nominal rate where this robot differs (e.g. /feedback/joint=100)",
    )
    c.add_argument("--list", action="store_true", help="list the checks and exit")
    client_options(c, "seconds to wait for each reply, message and motion (default 10)")
    c.set_defaults(func=cmd_check)


def _rates(items: list[str]) -> dict[str, float]:
    from schemas import BY_NAME

    out = {}
    for item in items:
        name, sep, hz = item.partition("=")
        e = BY_NAME.get(name.strip())
        try:
            value = float(hz)
        except ValueError:
            value = -1.0
        if not sep or e is None or e.kind != "pub" or not value > 0:
            raise CliError(f"--rate {item!r}: write NAME=HZ with a topic and a rate > 0", USAGE)
        out[e.name] = value
    return out


def cmd_check(args: argparse.Namespace) -> int:
    from gateway.check import Context, Options, run, select
    from gateway.check.report import as_json, counts, write_junit

    checks = select(args.only, args.skip)
    if not checks:
        raise CliError("--only / --skip select no check (rgw check --list shows them)", USAGE)
    if args.list:
        for c in checks:
            flag = " [--allow-base]" if c.base else " [--allow-motion]" if c.motion else ""
            print(f"{c.name}{flag}  ({c.doc}) {c.summary}")
        return OK
    opts = Options(
        allow_motion=args.allow_motion,
        allow_base=args.allow_base,
        duration=args.duration,
        timeout=timeout_of(args),
        rates=_rates(args.rate),
    )
    t0 = time.monotonic()
    with connect(args) as robot:
        ctx = Context(robot, opts)
        try:
            outcomes = run(ctx, checks)
        finally:
            ctx.close()
        info = robot.info
    wall = time.monotonic() - t0
    if args.junit:
        write_junit(args.junit, outcomes)
    n = counts(outcomes)
    code = FAILED if n["fail"] else OK
    if args.json:
        about = {
            "locator": ", ".join(locators(args)),
            "backend": info.backend,
            "names": info.names,
            "seconds": round(wall, 3),
            "exit": code,
        }
        print(json.dumps(as_json(outcomes, about), indent=2))
        return code
    _table(
        outcomes,
        f"rgw check: {', '.join(locators(args))} (backend {info.backend}, names {info.names})",
        wall,
    )
    return code


def _table(outcomes: list[Outcome], title: str, wall: float) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from gateway.check.report import counts

    console = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 160)
    table = Table(box=None, pad_edge=False, show_edge=False, title=title)
    table.add_column("CHECK", no_wrap=True)
    table.add_column("RESULT", no_wrap=True)
    table.add_column("S", justify="right", no_wrap=True)
    table.add_column("DETAIL")
    style = {"pass": "green", "skip": "yellow", "fail": "bold red"}
    for o in outcomes:
        table.add_row(
            o.name,
            f"[{style[o.status]}]{o.status.upper()}[/]",
            f"{o.seconds:.1f}",
            escape(o.detail),
        )
    console.print(table)
    n = counts(outcomes)
    console.print(
        f"{len(outcomes)} checks: {n['pass']} passed, {n['fail']} failed, {n['skip']} skipped "
        f"in {wall:.1f} s"
    )
