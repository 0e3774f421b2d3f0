"""``rgw info``, ``echo``, ``pub`` and ``call``: one gateway, through the public SDK."""

from __future__ import annotations

import argparse
import itertools
import json
import queue
import re
import signal
import sys
import threading
import time
from collections import deque
from typing import Any, Final

import msgspec

from schemas import MESSAGES, SERVICES, Clock, Event, GatewayInfo
from schemas import message_type as topic_type

from . import names
from .common import Subparsers, client_options, command, connect, timeout_of
from .exitcodes import FAILED, OK, REJECTED, TIMEOUT, UNAVAILABLE, USAGE, CliError
from .inputs import message
from .output import Printer, builtins, check_field, output_options

INFO_EXAMPLES = """
rgw info                        # what the gateway on 127.0.0.1:7447 serves, as a table
rgw info --json | jq '.endpoints[] | select(.available) | .name'
rgw info /feedback/joint        # one endpoint, like `ros2 topic info`
"""
ECHO_EXAMPLES = """
rgw echo /feedback/joint        # decoded; indented on a terminal, JSON lines in a pipe
rgw echo /feedback/joint --once --field position
rgw echo /feedback/joint --hz   # rate statistics, like `ros2 topic hz`
rgw echo /feedback/joint --jsonl | jq .position[0]
rgw echo _gateway/events        # why commands were refused
rgw echo _gateway/navigation --field state   # what became of the newest base goal
rgw echo /map --once --field info            # the loaded map's size and origin
rgw echo /feedback/robot_server_state --timeout 2   # exit 7 if nothing comes in 2 s
rgw echo /camera/left_eye --save shots --count 10   # ten PNG files in shots/
rgw echo /camera/left_eye --bw  # bandwidth, like `ros2 topic bw`
"""
PUB_EXAMPLES = """
rgw pub /control/joint_position '{name: [NECK1], position: [0.3]}'   # once; exit 4/5 if refused
rgw pub /control/cmd_vel '{linear: {x: 0.2}}' --rate 10
rgw pub /control/cmd_vel '{"linear": {"x": 0.2}}' --rate 10 --count 30   # JSON works too
"""
CALL_EXAMPLES = """
rgw call /map_manager/get_map_list
rgw call /control/set_property '{property_type: SpeedRatio, value: 0.5}'
rgw call /control/set_property '{property_type: SwitchRunMode, value: 2}' --field success
"""
#: Seconds ``rgw pub`` watches ``_gateway/events`` for the gateway's refusal of what it
#: published (a topic has no reply: a refusal is an event record, sent at once).
REFUSAL_WINDOW: Final = 0.5


_AT = re.compile(r"(?P<msg>.*?)\s*-\s*at `\$\.?(?P<path>[^`]*)`$")


def register(sub: Subparsers) -> None:
    i = command(sub, "info", "show what a running gateway serves", INFO_EXAMPLES)
    i.add_argument(
        "name", nargs="?", default=None, help="one endpoint: served name, type, availability"
    )
    i.add_argument("--json", action="store_true", help="the raw _gateway/info reply, as JSON")
    client_options(i)
    i.set_defaults(func=cmd_info)

    e = command(sub, "echo", "print the messages of a topic", ECHO_EXAMPLES)
    e.add_argument(
        "name",
        help="topic name (plain or sim twin), or a topic of the gateway's own: /map, /tf, "
        "_gateway/events, _gateway/navigation, _gateway/navigation/path, /clock, "
        "_sim/ground_truth",
    )
    e.add_argument("--hz", action="store_true", help="print rate statistics instead")
    e.add_argument(
        "--bw", action="store_true", help="print the bandwidth instead, like `ros2 topic bw`"
    )
    e.add_argument(
        "--save",
        default=None,
        metavar="DIR",
        help="write camera images into DIR as numbered PNG (Image) or JPEG/PNG "
        "(CompressedImage) files instead of printing them",
    )
    e.add_argument("--window", type=int, default=1000, help="samples in the --hz window")
    e.add_argument("--count", type=int, default=0, help="stop after N messages")
    e.add_argument("--once", action="store_true", help="print one message and exit")
    output_options(e)
    client_options(
        e,
        "seconds to wait for the gateway, then for each message: exit 7 when none comes "
        "(default: wait for messages for ever)",
    )
    e.set_defaults(func=cmd_echo)

    pu = command(sub, "pub", "publish a command (checked before it is sent)", PUB_EXAMPLES)
    pu.add_argument("name")
    pu.add_argument("message", help="the message, YAML flow syntax or JSON")
    pu.add_argument("--rate", type=float, default=0.0, help="repeat at HZ until Ctrl-C")
    pu.add_argument("--count", type=int, default=0, help="with --rate, stop after N")
    pu.add_argument(
        "--once", "-1", action="store_true", help="publish one message and exit (the default)"
    )
    pu.add_argument(
        "--check",
        type=float,
        default=REFUSAL_WINDOW,
        metavar="S",
        help="seconds to watch _gateway/events for the gateway's refusal after publishing "
        f"(exit 4 or 5 with its reason; default {REFUSAL_WINDOW:g}, 0: do not wait)",
    )
    client_options(pu)
    pu.set_defaults(func=cmd_pub)

    c = command(sub, "call", "call a service", CALL_EXAMPLES)
    c.add_argument("name")
    c.add_argument("request", nargs="?", default="{}", help="the request, YAML flow syntax or JSON")
    output_options(c)
    client_options(c)
    c.set_defaults(func=cmd_call)


#: msgspec's names of JSON types, as a person reads them.
_KINDS: Final = {
    "object": "a mapping {...}",
    "array": "a list [...]",
    "str": "a string",
    "int": "an integer",
    "float": "a number",
    "bool": "true or false",
    "null": "nothing (null)",
}
_EXPECTED = re.compile(r"Expected `(?P<want>[^`]+)`, got `(?P<got>[^`]+)`")


def plain_words(text: str) -> str:
    """msgspec's "Expected `object`, got `int`" as "expected a mapping {...}, got an
    integer" (its wording names Python-side types a CLI user never wrote)."""

    def kind(name: str) -> str:
        return " or ".join(_KINDS.get(k.strip(), k.strip()) for k in name.split("|"))

    return _EXPECTED.sub(
        lambda m: f"expected {kind(m.group('want'))}, got {kind(m.group('got'))}", text
    )


def check(msg: Any, type_: type[msgspec.Struct]) -> Any:
    """``msg`` as ``type_``, or a USAGE CliError naming the field: before any connection."""
    try:
        return msgspec.convert(msg, type_)
    except msgspec.ValidationError as e:
        text = plain_words(str(e))
        m = _AT.match(text)
        if m is not None:
            path = m.group("path").replace("].", "]").replace(".[", "[")
            text = f"{path}: {m.group('msg')}" if path else m.group("msg")
        raise CliError(f"{text}; nothing was sent", USAGE) from None


# --- info -----------------------------------------------------------------------------


def cmd_info(args: argparse.Namespace) -> int:
    e = None
    if args.name is not None:
        e = names.endpoint(args.name, ("pub", "sub", "srv", "act"))
    with connect(args) as robot:
        info: GatewayInfo = robot.info
    if e is not None:
        return _one(args.name, e, info, args.json)
    if args.json:
        print(msgspec.json.encode(info).decode())
        return OK
    from rich.console import Console
    from rich.table import Table

    console = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 200)
    ns = info.namespace or "(none)"
    console.print(
        f"[bold]{info.name}[/bold] {info.version}, contract {info.contract_version}, "
        f"backend [bold]{info.backend}[/bold], clock {info.clock}, names {info.names}, "
        f"namespace {ns}, encoding {info.encoding}"
        + (f", state in {info.state_dir}" if info.state_dir else "")
    )
    if info.upstream:
        console.print(f"in front of: {info.upstream}", markup=False)
    table = Table(box=None, pad_edge=False, show_edge=False)
    for col in ("NAME", "KIND", "TYPE", "AVAILABLE"):
        table.add_column(col, no_wrap=True)
    for ep in info.endpoints:
        table.add_row(
            ep.name,
            ep.kind,
            ep.type,
            "yes" if ep.available else "[red]no[/red]",
        )
    console.print(table)
    up = sum(1 for ep in info.endpoints if ep.available)
    console.print(f"{len(info.endpoints)} endpoints, {up} available")
    if info.topics:
        console.print(
            f"the gateway's own topics (rgw echo): {', '.join(info.topics)}", markup=False
        )
    best_effort = [ep.name for ep in info.endpoints if _best_effort(ep.name)]
    if best_effort:
        console.print(
            f"ROS 2 (rgw ros2-bridge): {len(best_effort)} topics are best effort (sensor "
            "data QoS, as ROS sensor drivers publish; a subscriber with the default "
            f"reliable QoS gets nothing): {', '.join(best_effort)}"
        )
    return OK


def _best_effort(name: str) -> bool:
    from schemas import BY_NAME

    e = BY_NAME.get(name)
    return e is not None and e.ros_best_effort


def _one(name: str, e: Any, info: GatewayInfo, as_json: bool) -> int:
    """``rgw info NAME``: the endpoint as the catalog has it and as this gateway serves it."""
    served = next(
        (ep for ep in info.endpoints if ep.plain_name == e.name or ep.name == e.name), None
    )
    row = {
        "name": e.name,
        "served_as": served.name if served else "",
        "key": served.key if served else "",
        "kind": e.kind,
        "type": e.type,
        "available": bool(served and served.available),
        "section": e.section,
        "summary": e.summary,
    }
    if e.kind == "pub":
        row["ros_qos"] = (
            "best effort, depth 5 (sensor data QoS): subscribe with best effort in ROS"
            if e.ros_best_effort
            else "reliable, depth 10"
        )
    if as_json:
        print(json.dumps(row))
    else:
        for k, v in row.items():
            print(f"{k + ':':<11} {v}")
    if served is None or not served.available:
        return UNAVAILABLE
    return OK


# --- echo -----------------------------------------------------------------------------


class Rate:
    """``ros2 topic hz``-style statistics over a window of arrival intervals."""

    def __init__(self, window: int) -> None:
        self.times: deque[float] = deque(maxlen=window + 1)
        self.lock = threading.Lock()
        self.count = 0

    def tick(self) -> None:
        with self.lock:
            self.times.append(time.monotonic())
            self.count += 1

    def last(self) -> float | None:
        with self.lock:
            return self.times[-1] if self.times else None

    def report(self) -> str | None:
        with self.lock:
            t = list(self.times)
        if len(t) < 2:
            return None
        d = [b - a for a, b in itertools.pairwise(t)]
        import statistics  # on use: it imports fractions and decimal

        mean = statistics.fmean(d)
        sd = statistics.pstdev(d)
        return (
            f"average rate: {1 / mean:.3f}\n\tmin: {min(d):.3f}s max: {max(d):.3f}s "
            f"std dev: {sd:.5f}s window: {len(d) + 1}"
        )


def echo_type(name: str) -> type[msgspec.Struct]:
    n = names.canonical(name)
    if n == "_gateway/events":
        return Event
    if n == "/clock":
        return Clock
    own = names.own_topic(name)
    if own is not None:
        return MESSAGES[own.type]
    return topic_type(names.endpoint(name, ("pub",)))


class Bandwidth:
    """``ros2 topic bw``-style figures over a window of payload sizes (bytes on the wire)."""

    def __init__(self, window: int) -> None:
        self.samples: deque[tuple[float, int]] = deque(maxlen=window)
        self.lock = threading.Lock()
        self.count = 0

    def add(self, size: int) -> None:
        with self.lock:
            self.samples.append((time.monotonic(), size))
            self.count += 1

    def last(self) -> float | None:
        with self.lock:
            return self.samples[-1][0] if self.samples else None

    def report(self) -> str | None:
        with self.lock:
            s = list(self.samples)
        if len(s) < 2:
            return None
        sizes = [n for _, n in s]
        span = max(s[-1][0] - s[0][0], 1e-9)
        rate = sum(sizes[1:]) / span
        return (
            f"average: {_bytes(rate)}/s\n\tmean: {_bytes(sum(sizes) / len(sizes))} "
            f"min: {_bytes(min(sizes))} max: {_bytes(max(sizes))} window: {len(s)}"
        )


def _bytes(n: float) -> str:
    for unit in ("B", "KB", "MB"):
        if n < 1000:
            return f"{n:.2f} {unit}"
        n /= 1000
    return f"{n:.2f} GB"


class _Saving:
    """The echo loop's printer for ``--save``: each message a file, a line saying so."""

    def __init__(self, saver: Any) -> None:
        self.saver = saver

    def emit(self, msg: Any) -> None:
        print(self.saver.save(msg), flush=True)


def cmd_echo(args: argparse.Namespace) -> int:
    type_ = echo_type(args.name)
    if args.field:
        check_field(type_, args.field)
    if args.save and (args.hz or args.bw):
        raise CliError("--save writes the messages; --hz and --bw only measure them", USAGE)
    limit = 1 if args.once else args.count
    printer: Any = Printer(args.jsonl, args.field)
    if args.save:
        from .images import Saver

        printer = _Saving(Saver(args.save, type_.__name__))
    gap = args.timeout  # None: wait for messages for ever
    inbox: queue.Queue[Any] = queue.Queue(maxsize=1000)
    dropped = [0]
    rate = Rate(args.window)

    def on(msg: Any) -> None:
        rate.tick()
        if args.hz:
            return
        try:
            inbox.put_nowait(msg)
        except queue.Full:
            dropped[0] += 1

    with connect(args) as robot:
        n = names.canonical(args.name)
        if n == "_gateway/events":
            sub: Any = robot.events(on)
        elif n == "/clock":
            if robot.info.clock != "sim":
                raise CliError(
                    f"/clock: this gateway's clock is {robot.info.clock!r}; only a simulator "
                    "publishes /clock",
                    UNAVAILABLE,
                )
            sub = robot.node.subscribe("/clock", Clock, on)
        elif (own := names.own_topic(args.name)) is not None:
            names.check_published(args.name, own, robot.info)
            if args.bw:
                return _bandwidth(args, robot, gap, own.name)
            sub = robot.subscribe(own.name, on, keep=1)
        else:
            names.check_served(args.name, names.endpoint(args.name, ("pub",)), robot.info)
            if args.bw:
                return _bandwidth(args, robot, gap, robot.resolve(args.name)[0])
            sub = robot.subscribe(args.name, on, keep=1)
        try:
            return _echo_loop(args, printer, inbox, rate, limit, gap, dropped)
        finally:
            (sub.close if hasattr(sub, "close") else sub.undeclare)()


def _bandwidth(args: argparse.Namespace, robot: Any, gap: float | None, served: str) -> int:
    """``--bw``: the payloads' sizes as they come (not decoded), reported each second."""
    bw = Bandwidth(args.window)
    key = robot.node.key(served)
    sub = robot.node.session.declare_subscriber(key, lambda sample: bw.add(len(sample.payload)))
    last = time.monotonic()
    try:
        while True:
            time.sleep(1.0)
            t = bw.last()
            if t is not None and t > last:
                last = t
            r = bw.report()
            print(r if r else "no new messages", flush=True)
            if args.count and bw.count >= args.count:
                return OK
            if gap is not None and time.monotonic() - last > gap:
                raise CliError(f"{args.name}: no message within {gap:g} s", TIMEOUT)
    except KeyboardInterrupt:
        return OK
    finally:
        sub.undeclare()


def _echo_loop(
    args: argparse.Namespace,
    printer: Any,
    inbox: queue.Queue[Any],
    rate: Rate,
    limit: int,
    gap: float | None,
    dropped: list[int],
) -> int:
    count = 0
    last = time.monotonic()
    next_report = last + 1.0
    try:
        while True:
            try:
                msg = inbox.get(timeout=0.1)
            except queue.Empty:
                msg = None
            now = time.monotonic()
            if args.hz:
                t = rate.last()
                if t is not None and t > last:
                    last = t
                if now >= next_report:
                    r = rate.report()
                    print(r if r else "no new messages", flush=True)
                    next_report += 1.0
                if limit and rate.count >= limit:
                    return OK
            elif msg is not None:
                last = now
                printer.emit(msg)
                count += 1
                if limit and count >= limit:
                    return OK
            if gap is not None and now - last > gap:
                what = "further message" if count else "message"
                raise CliError(f"{args.name}: no {what} within {gap:g} s", TIMEOUT)
    except KeyboardInterrupt:
        return OK
    finally:
        if dropped[0]:
            print(f"rgw echo: {dropped[0]} messages not printed (too fast)", file=sys.stderr)


# --- pub ------------------------------------------------------------------------------


def cmd_pub(args: argparse.Namespace) -> int:
    e = names.endpoint(args.name, ("sub",))
    type_ = topic_type(e)
    msg = check(message(args.message, type_), type_)
    with connect(args) as robot:
        names.check_served(args.name, e, robot.info)
        served = robot.resolve(args.name)[0]
        refusals: queue.Queue[Event] = queue.Queue()

        def on_event(ev: Event) -> None:
            if ev.source in (served, e.name) and ev.level == "error":
                refusals.put(ev)

        # subscribed before the first publish, so that its refusal cannot be missed
        with robot.events(on_event):
            robot.publish(args.name, msg)
            n = 1
            if args.rate > 0 and not args.once:
                stop = threading.Event()
                signal.signal(signal.SIGINT, lambda *_: stop.set())
                period = 1.0 / args.rate
                next_t = time.monotonic() + period
                while not stop.is_set() and not (args.count and n >= args.count):
                    stop.wait(max(0.0, next_t - time.monotonic()))
                    if stop.is_set() or not refusals.empty():
                        break
                    robot.publish(args.name, msg)
                    n += 1
                    next_t += period
            try:
                ev = refusals.get(timeout=args.check)
            except queue.Empty:
                if n > 1:
                    print(f"published {n} messages", file=sys.stderr)
                return OK
    field = f" (field {ev.field})" if ev.field else ""
    sent = "the message" if n == 1 else f"{n} messages"
    print(
        f"rgw pub: {args.name}: the gateway refused {sent}: {ev.message}{field} [{ev.code}]",
        file=sys.stderr,
    )
    return error_code(ev.code)


# --- call -----------------------------------------------------------------------------


def call_sim(args: argparse.Namespace) -> int:
    """``rgw call _sim/...``: a simulator's own service (docs/wire.md, "Sim-only keys");
    a refusal exits as a service's does, a hardware gateway's silence as a timeout."""
    from gateway.client import ServiceError
    from gateway.transport.keys import key_of
    from schemas.protocol import SIM_REQUESTS, SimReply

    name = args.name.strip("/")
    req_type = SIM_REQUESTS.get(name)
    if req_type is None:
        raise CliError(
            f"{args.name}: no _sim/ service of that name; they are {', '.join(SIM_REQUESTS)} "
            "(see `rgw list --sim`)",
            USAGE,
        )
    req = check(message(args.request, req_type), req_type)
    printer = Printer(args.jsonl, args.field)
    with connect(args) as robot:
        try:
            res = robot.node.query(
                key_of(name, robot.node.namespace), SimReply, req, timeout_of(args)
            )
        except ServiceError as err:
            field = f" (field {err.field})" if err.field else ""
            print(f"rgw: {name} refused: {err.message}{field} [{err.code}]", file=sys.stderr)
            return error_code(err.code)
        except TimeoutError:
            raise CliError(
                f"{name}: no reply within {timeout_of(args):g} s (only `rgw sim` serves _sim/)",
                TIMEOUT,
            ) from None
    printer.emit(res)
    if not res.success:
        print(f"rgw: {name}: success: false: {res.message or 'no message'}", file=sys.stderr)
        return FAILED
    return OK


def error_code(code: str) -> int:
    """The exit status of a service's ``reply_err`` code (or a refusal's event code)."""
    if code in ("unavailable", "not_fitted"):
        return UNAVAILABLE
    if code == "error":
        return FAILED
    return REJECTED


def _one_terminal() -> bool:
    """Whether stdout and stderr are both a terminal, where a person reads both: what
    the reply printed on stdout is then not said again on stderr."""
    return sys.stdout.isatty() and sys.stderr.isatty()


def cmd_call(args: argparse.Namespace) -> int:
    from gateway.client import ServiceError

    if args.name.strip("/").startswith("_sim/"):
        return call_sim(args)
    e = names.endpoint(args.name, ("srv",))
    req_type = SERVICES[e.type].Request
    req = check(message(args.request, req_type), req_type)
    if args.field:
        check_field(SERVICES[e.type].Response, args.field)
    printer = Printer(args.jsonl, args.field)
    with connect(args) as robot:
        try:
            res = robot.call(args.name, req, timeout=timeout_of(args))
        except ServiceError as err:
            field = f" (field {err.field})" if err.field else ""
            if printer.jsonl:
                printer.field = None
                printer.emit({"error": {"code": err.code, "message": err.message,
                                        "field": err.field}})  # fmt: skip
            if not (printer.jsonl and _one_terminal()):  # said once where a person reads
                print(
                    f"rgw call: {args.name} refused: {err.message}{field} [{err.code}]",
                    file=sys.stderr,
                )
            return error_code(err.code)
        except TimeoutError:
            raise CliError(
                f"{args.name}: no reply within {timeout_of(args):g} s", TIMEOUT
            ) from None
    printer.emit(res)
    body = builtins(res)
    if isinstance(body, dict) and body.get("success") is False:
        why = body.get("message") or "no message"
        if not (_one_terminal() and (args.field is None or args.field == "message")):
            # the reply just printed says it on a terminal; a pipe's reader is a program
            print(f"rgw call: {args.name}: success: false: {why}", file=sys.stderr)
        return FAILED
    return OK
