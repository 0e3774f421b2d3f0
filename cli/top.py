"""``rgw top``: the robot at a glance, live, in the terminal (rich.live).

Mode and start-up mode, the controller's status, run mode and request ids, the 20
joints (position against their limits, velocity, torque, temperature, motor status and
errors), the base (odometry pose and speed), the hands or grippers, and the last
records of ``_gateway/events``. ``--once`` prints one snapshot and exits (for scripts,
tests and bug reports); otherwise it redraws ``--rate`` times a second until Ctrl-C.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections import deque
from typing import Any, Final

from schemas import JOINT_NAMES, MOTOR_ERRORS

from .common import Subparsers, client_options, command, connect, timeout_of
from .exitcodes import OK, TIMEOUT, CliError

EXAMPLES = """
rgw top                         # live; Ctrl-C quits
rgw top --once                  # one snapshot, e.g. for a bug report
rgw top -e 127.0.0.1:7450 --rate 10
"""
TOPICS: Final = (
    "/supervisor/system_status",
    "/feedback/robot_server_state",
    "/feedback/joint",
    "/feedback/odom",
    "/feedback/hand/left",
    "/feedback/hand/right",
    "/feedback/gripper/left",
    "/feedback/gripper/right",
)
TOOL_STATES: Final = {0: "idle", 1: "running", 2: "stall", 3: "unknown"}


def register(sub: Subparsers) -> None:
    t = command(sub, "top", "a live dashboard of the robot in the terminal", EXAMPLES)
    t.add_argument("--once", action="store_true", help="print one snapshot and exit")
    t.add_argument("--rate", type=float, default=4.0, help="redraws a second (default 4)")
    client_options(
        t, "seconds to wait for the gateway and, with --once, for the first state (default 10)"
    )
    t.set_defaults(func=cmd_top)


class State:
    """The latest message of each topic and the last events, written by Zenoh's threads."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.latest: dict[str, Any] = {}
        self.events: deque[Any] = deque(maxlen=5)

    def on(self, name: str) -> Any:
        def put(msg: Any) -> None:
            with self.lock:
                self.latest[name] = msg

        return put

    def on_event(self, ev: Any) -> None:
        with self.lock:
            self.events.append(ev)

    def snapshot(self) -> tuple[dict[str, Any], list[Any]]:
        with self.lock:
            return dict(self.latest), list(self.events)


def _gauge(q: float, lo: float, hi: float, width: int = 12) -> str:
    """Where ``q`` sits between the limits: ``[----|-------]``, red near either end."""
    f = (q - lo) / (hi - lo) if hi > lo else 0.5
    k = min(width - 1, max(0, int(f * width)))
    bar = "-" * k + "|" + "-" * (width - 1 - k)
    near = f < 0.05 or f > 0.95
    return f"[red]{bar}[/red]" if near else bar


#: Below this many lines (or 100 columns) the dashboard is drawn compact, to fit a
#: terminal of 80x24: the joints in two columns, fewer columns, the last two events.
COMPACT_BELOW: Final = (100, 40)


def render(info: Any, latest: dict[str, Any], events: list[Any], compact: bool = False) -> Any:
    from rich.console import Group
    from rich.table import Table

    parts: list[Any] = []
    head = Table.grid(padding=(0, 2))
    sys_ = latest.get("/supervisor/system_status")
    st = latest.get("/feedback/robot_server_state")
    mode = (
        f"{sys_.current_mode.mode_name or sys_.current_mode.mode} "
        f"(start-up {sys_.startup_mode.mode_name or sys_.startup_mode.mode})"
        if sys_ is not None
        else "?"
    )
    status = "?" if st is None else st.status
    style = {"Error": "bold red", "Running": "green", "Idle": "cyan"}.get(status, "yellow")
    head.add_row(
        f"[bold]{info.name}[/bold] {info.version} backend [bold]{info.backend}[/bold]",
        f"mode [bold]{mode}[/bold]",
        f"status [{style}]{status}[/{style}]",
    )
    if st is not None:
        head.add_row(
            f"run mode {st.run_mode}",
            f"ids queued {st.latest_queued_id} finished {st.latest_finished_id}",
            f"error-dropped {st.latest_errordrop_id}",
        )
    parts.append(head)
    if compact:
        grid = Table.grid(padding=(0, 2))
        js = latest.get("/feedback/joint")
        grid.add_row(_joints(js, st, JOINT_NAMES[:10]), _joints(js, st, JOINT_NAMES[10:]))
        parts.append(grid)
    else:
        parts.append(_joints(latest.get("/feedback/joint"), st))
    parts.append(_base_and_tools(latest, compact))
    ev = Table(title="events (_gateway/events)", title_justify="left", box=None)
    ev.add_column("LEVEL", no_wrap=True)
    ev.add_column("SOURCE", no_wrap=True)
    ev.add_column("MESSAGE", no_wrap=compact, overflow="ellipsis")
    for e in (events or [])[-2 if compact else 0 :]:
        ev.add_row(e.level, e.source, f"{e.message} [{e.code}]")
    if not events:
        ev.add_row("", "", "none")
    parts.append(ev)
    return Group(*parts)


def _joints(js: Any, st: Any, only: tuple[str, ...] | None = None) -> Any:
    """The joints' table; with ``only`` (compact), those joints in fewer columns."""
    from rich.table import Table

    from gateway.robot.description import BY_JOINT  # numpy: only when drawing

    t = Table(title="joints", title_justify="left", box=None, pad_edge=False)
    cols = ("JOINT", "POS", "", "TAU", "TEMP") if only else (
        "JOINT", "POS rad", "LIMITS", "", "VEL", "TORQUE Nm", "TEMP C", "MOTOR"
    )  # fmt: skip
    for col in cols:
        t.add_column(col, justify="right" if col not in ("JOINT", "", "MOTOR") else "left")
    pos = dict(zip(js.name, js.position, strict=False)) if js is not None else {}
    vel = dict(zip(js.name, js.velocity, strict=False)) if js is not None else {}
    for i, n in enumerate(JOINT_NAMES):
        if only is not None and n not in only:
            continue
        lo, hi = BY_JOINT[n].range
        q = pos.get(n, math.nan)
        temp = st.motor_temperature[i] if st is not None and i < len(st.motor_temperature) else None
        tau = st.joint_torque[i] if st is not None and i < len(st.joint_torque) else None
        err = st.motor_error_code[i] if st is not None and i < len(st.motor_error_code) else 0
        mstat = st.motor_status[i] if st is not None and i < len(st.motor_status) else ""
        motor = mstat + (f" [red]{MOTOR_ERRORS.get(err, err)}[/red]" if err else "")
        hot = "" if temp is None else (f"[red]{temp:.0f}[/red]" if temp > 70 else f"{temp:.0f}")
        if only is not None:  # a motor error shows as the joint's name in red
            t.add_row(
                f"[red]{n}[/red]" if err else n,
                f"{q:+.2f}",
                _gauge(q, lo, hi, 8) if not math.isnan(q) else "",
                "" if tau is None else f"{tau:+.1f}",
                hot,
            )
            continue
        t.add_row(
            n,
            f"{q:+.3f}",
            f"[{lo:+.2f}, {hi:+.2f}]",
            _gauge(q, lo, hi) if not math.isnan(q) else "",
            f"{vel.get(n, math.nan):+.2f}",
            "" if tau is None else f"{tau:+.1f}",
            "" if temp is None else (f"[red]{temp:.1f}[/red]" if temp > 70 else f"{temp:.1f}"),
            motor,
        )
    return t


def _base_and_tools(latest: dict[str, Any], compact: bool = False) -> Any:
    from rich.table import Table

    t = Table(title="base and hands", title_justify="left", box=None, pad_edge=False)
    t.add_column("PART", no_wrap=True, min_width=10)
    t.add_column("STATE", no_wrap=compact, overflow="ellipsis")
    odom = latest.get("/feedback/odom")
    if odom is not None:
        p, o = odom.pose.pose.position, odom.pose.pose.orientation
        yaw = math.atan2(2 * (o.w * o.z + o.x * o.y), 1 - 2 * (o.y * o.y + o.z * o.z))
        v = odom.twist.twist
        t.add_row(
            "base",
            f"x {p.x:+.3f} m  y {p.y:+.3f} m  yaw {math.degrees(yaw):+.1f} deg  "
            f"v {v.linear.x:+.2f}/{v.linear.y:+.2f} m/s  w {v.angular.z:+.2f} rad/s",
        )
    for side in ("left", "right"):
        tools = {k: latest.get(f"/feedback/{k}/{side}") for k in ("hand", "gripper")}
        fitted = {k: m for k, m in tools.items() if m is not None and set(m.state) != {3}}
        for kind, m in (fitted or tools).items():  # the tool fitted; both if neither says
            if m is None:
                continue
            states = {TOOL_STATES.get(s, str(s)) for s in m.state}
            pos = " ".join(f"{x:.0f}" for x in m.position)
            t.add_row(f"{kind} {side}", f"{pos} %  ({', '.join(sorted(states)) or '?'})")
    return t


def cmd_top(args: argparse.Namespace) -> int:
    state = State()
    with connect(args) as robot:
        up = {e.plain_name or e.name for e in robot.info.endpoints if e.available}
        subs = [robot.subscribe(n, state.on(n), keep=1) for n in TOPICS if n in up]
        subs.append(robot.events(state.on_event))
        try:
            if args.once:
                return _once(args, robot.info, state, up)
            return _live(args, robot.info, state)
        finally:
            for s in subs:
                s.close()


def _once(args: argparse.Namespace, info: Any, state: State, up: set[str]) -> int:
    from rich.console import Console

    want = {"/feedback/joint", "/feedback/robot_server_state", "/supervisor/system_status"} & up
    deadline = time.monotonic() + timeout_of(args)
    while True:
        latest, events = state.snapshot()
        if want <= set(latest):
            break
        if time.monotonic() > deadline:
            missing = ", ".join(sorted(want - set(latest)))
            raise CliError(f"no {missing} within {timeout_of(args):g} s", TIMEOUT)
        time.sleep(0.02)
    console = Console(width=None if sys.stdout.isatty() else 120)
    console.print(render(info, latest, events, _compact(console)))
    return OK


def _compact(console: Any) -> bool:
    """Whether the terminal is too small for the full dashboard (see COMPACT_BELOW)."""
    if not console.is_terminal:
        return False
    width, height = console.size
    return bool(width < COMPACT_BELOW[0] or height < COMPACT_BELOW[1])


def _live(args: argparse.Namespace, info: Any, state: State) -> int:
    from rich.live import Live

    period = 1.0 / max(0.5, args.rate)
    try:
        with Live(auto_refresh=False, screen=False) as live:
            while True:
                small = _compact(live.console)  # the terminal may be resized
                live.update(render(info, *state.snapshot(), small), refresh=True)
                time.sleep(period)
    except KeyboardInterrupt:
        return OK
