"""``rgw doctor``: is a gateway there, and is it healthy? Like ``ros2 doctor --report``.

Checks, in order: the locator (a TCP connect, so a missing gateway is reported at once),
the gateway's answer and versions against this rgw's, the endpoints it serves and which
are unavailable, the clock (a simulator's speed, or a wall clock's skew from this
machine's), the rates of the main topics over ``--duration`` seconds, the robot's own
state (status, motor errors, temperatures) and the refusals on ``_gateway/events``.

Each check is ok, warn or fail. Exit status: 0 when nothing failed (warnings included),
1 when a check failed, 6 when no gateway answered.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Final, Literal

from schemas import Clock, GatewayInfo
from schemas.protocol import CONTRACT_VERSION

from .common import Subparsers, client_options, command, connect, locators, probe, timeout_of
from .exitcodes import FAILED, NO_GATEWAY, OK, CliError

EXAMPLES = """
rgw doctor                      # the gateway on 127.0.0.1:7447
rgw doctor -e 127.0.0.1:7450 --duration 5
rgw doctor --json | jq '.checks[] | select(.level != "ok")'
"""
#: Topics whose rate is measured, with the least rate that is healthy (Hz).
MAIN_TOPICS: Final = (
    ("/feedback/joint", 50.0),
    ("/feedback/robot_server_state", 10.0),
    ("/supervisor/system_status", 0.3),
    ("/feedback/odom", 5.0),
    ("/imu/chassis/refined", 5.0),
    ("/laser_scan/front", 1.0),
)
HOT_C: Final = 70.0

Level = Literal["ok", "warn", "fail"]


@dataclass
class Check:
    name: str
    level: Level
    detail: str


@dataclass
class Report:
    locator: str
    checks: list[Check] = field(default_factory=list)
    exit: int = OK

    def add(self, name: str, level: Level, detail: str) -> None:
        self.checks.append(Check(name, level, detail))


def register(sub: Subparsers) -> None:
    d = command(sub, "doctor", "check a gateway: reachable, versions, endpoints, rates", EXAMPLES)
    d.add_argument(
        "--duration", type=float, default=2.0, metavar="S", help="seconds to measure rates"
    )
    d.add_argument("--json", action="store_true", help="the report as JSON")
    client_options(d)
    d.set_defaults(func=cmd_doctor)


class Counter:
    def __init__(self) -> None:
        self.times: list[float] = []
        self.first: Any = None
        self.last: Any = None
        self.lock = threading.Lock()

    def __call__(self, msg: Any) -> None:
        with self.lock:
            self.times.append(time.monotonic())
            if self.first is None:
                self.first = msg
            self.last = msg

    def hz(self, window: float) -> float:
        with self.lock:
            t = list(self.times)
        if len(t) >= 2:
            return (len(t) - 1) / max(t[-1] - t[0], 1e-9)
        return len(t) / window


def _versions(rep: Report, info: GatewayInfo) -> None:
    from .main import rgw_version

    mine = CONTRACT_VERSION.split(".")
    theirs = (info.contract_version or "0.0").split(".")
    detail = f"gateway {info.version}, contract {info.contract_version}; {rgw_version()}"
    if theirs[0] != mine[0]:
        rep.add("versions", "fail", detail + ": the major contract versions differ")
    elif theirs[:2] != mine[:2]:
        rep.add("versions", "warn", detail + ": the minor contract versions differ")
    else:
        rep.add("versions", "ok", detail)


def _endpoints(rep: Report, info: GatewayInfo) -> set[str]:
    """The served endpoints counted as ``rgw info`` counts them (one per served name, so
    served = available + unavailable); a warning only when a main topic is missing: the
    rest may be unavailable by design (services of another system mode, cameras the sim
    runs without, the tool an arm does not carry)."""
    up = {e.plain_name or e.name for e in info.endpoints if e.available}
    n_up = sum(1 for e in info.endpoints if e.available)
    down = [e.name for e in info.endpoints if not e.available]
    detail = f"{len(info.endpoints)} served, {n_up} available (backend {info.backend})"
    if not down:
        rep.add("endpoints", "ok", detail)
        return up
    more = f" and {len(down) - 5} more" if len(down) > 5 else ""
    missing = [name for name, _ in MAIN_TOPICS if name not in up]
    served_main = [name for name in missing if any(e.plain_name == name for e in info.endpoints)]
    level: Level = "warn" if served_main else "ok"
    detail += f", {len(down)} unavailable: {', '.join(down[:5])}{more}"
    if served_main:
        detail += f"; main topics among them: {', '.join(served_main)}"
    rep.add("endpoints", level, detail)
    return up


def _measure(robot: Any, up: set[str], duration: float) -> tuple[dict[str, Counter], Any, Any]:
    counters: dict[str, Counter] = {}
    subs = []
    for name, _ in MAIN_TOPICS:
        if name in up:
            counters[name] = Counter()
            subs.append(robot.subscribe(name, counters[name], keep=1))
    events = Counter()
    subs.append(robot.events(events))
    clock = Counter()
    clock_sub = None
    if robot.info.clock == "sim":
        clock_sub = robot.node.subscribe("/clock", Clock, clock)
    time.sleep(duration)
    for s in subs:
        s.close()
    if clock_sub is not None:
        clock_sub.undeclare()
    return counters, events, clock


def _clock(rep: Report, info: GatewayInfo, clock: Counter, joint: Counter | None) -> None:
    if info.clock == "sim":
        with clock.lock:
            first, last, t = clock.first, clock.last, list(clock.times)
        if last is None or len(t) < 2:
            rep.add("clock", "warn", "sim clock, but no /clock messages (paused?)")
            return
        sim = (last.clock.sec - first.clock.sec) + (last.clock.nanosec - first.clock.nanosec) * 1e-9
        speed = sim / max(t[-1] - t[0], 1e-9)
        rep.add("clock", "ok", f"sim clock, running at {speed:.2f} x real time")
        return
    if joint is None or joint.last is None:
        rep.add("clock", "ok", f"{info.clock} clock (no joint stamps to compare)")
        return
    st = joint.last.header.stamp
    skew = time.time() - (st.sec + st.nanosec * 1e-9)
    level: Level = "ok" if abs(skew) < 0.5 else "warn"
    rep.add("clock", level, f"{info.clock} clock, stamps {skew * 1e3:+.0f} ms from this machine's")


def _rates(rep: Report, counters: dict[str, Counter], duration: float) -> None:
    for name, least in MAIN_TOPICS:
        c = counters.get(name)
        if c is None:
            continue
        hz = c.hz(duration)
        if not c.times:
            rep.add(f"rate {name}", "warn", f"no message in {duration:g} s")
        elif hz < least:
            rep.add(f"rate {name}", "warn", f"{hz:.1f} Hz (expected at least {least:g})")
        else:
            rep.add(f"rate {name}", "ok", f"{hz:.1f} Hz")


def _robot_state(rep: Report, counters: dict[str, Counter]) -> None:
    c = counters.get("/feedback/robot_server_state")
    st = c.last if c is not None else None
    if st is None:
        return
    errors = [f"J{i}={e}" for i, e in enumerate(st.motor_error_code) if e]
    hot = max(st.motor_temperature, default=0.0)
    detail = f"status {st.status}, run mode {st.run_mode}, hottest motor {hot:.1f} deg C"
    level: Level = "ok"
    if st.status == "Error" or errors:
        level = "warn"
        detail += f"; motor errors: {', '.join(errors) or 'none'} (ClearError clears)"
    if hot > HOT_C:
        level = "warn"
        detail += f"; above {HOT_C:g} deg C"
    rep.add("robot", level, detail)


def _events(rep: Report, events: Counter, duration: float) -> None:
    n = len(events.times)
    if not n:
        rep.add("events", "ok", f"no refusals in {duration:g} s")
        return
    last = events.last
    rep.add(
        "events",
        "warn",
        f"{n} records in {duration:g} s; last: {last.source}: {last.message} [{last.code}]",
    )


def diagnose(args: argparse.Namespace) -> Report:
    locs = locators(args)
    rep = Report(", ".join(locs))
    try:
        probe(locs, timeout_of(args))
        robot = connect(args)
    except CliError as e:
        if e.code != NO_GATEWAY:
            raise
        rep.add("gateway", "fail", e.message)
        rep.exit = NO_GATEWAY
        return rep
    with robot:
        info = robot.info
        rep.add("gateway", "ok", f"{info.name} on {rep.locator}, backend {info.backend}")
        _versions(rep, info)
        up = _endpoints(rep, info)
        counters, events, clock = _measure(robot, up, args.duration)
        _clock(rep, info, clock, counters.get("/feedback/joint"))
        _rates(rep, counters, args.duration)
        _robot_state(rep, counters)
        _events(rep, events, args.duration)
    if any(c.level == "fail" for c in rep.checks):
        rep.exit = FAILED
    return rep


def cmd_doctor(args: argparse.Namespace) -> int:
    rep = diagnose(args)
    if args.json:
        print(json.dumps(asdict(rep), indent=2))
        return rep.exit
    from rich.console import Console
    from rich.table import Table

    console = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 160)
    table = Table(box=None, pad_edge=False, show_edge=False, title=f"rgw doctor: {rep.locator}")
    table.add_column("CHECK", no_wrap=True)
    table.add_column("RESULT", no_wrap=True)
    table.add_column("DETAIL")
    style = {"ok": "green", "warn": "yellow", "fail": "bold red"}
    for c in rep.checks:
        table.add_row(c.name, f"[{style[c.level]}]{c.level.upper()}[/]", c.detail)
    console.print(table)
    fails = sum(c.level == "fail" for c in rep.checks)
    warns = sum(c.level == "warn" for c in rep.checks)
    console.print(f"{len(rep.checks)} checks, {warns} warnings, {fails} failed")
    return rep.exit
