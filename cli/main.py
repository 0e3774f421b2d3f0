"""``rgw``: run the gateway, list endpoints, echo, publish, call, send actions, schemas."""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import signal
import statistics
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import msgspec

from schemas import ACTIONS, BY_NAME, ENDPOINTS, MESSAGES, SERVICES, STRUCTS, Event, type_of
from schemas.catalog import Profile

EXAMPLES = {
    "serve": "rgw serve                       # the gateway on tcp/127.0.0.1:7447, no robot\n"
    "rgw serve --backend mujoco --namespace r1 --names plain --listen tcp/127.0.0.1:7448",
    "sim": "rgw sim                         # the simulated robot on tcp/127.0.0.1:7447\n"
    "rgw sim --speed 5 --names plain     # five times real time, the robot's own names",
    "ros2-bridge": "rgw ros2-bridge                 # the gateway on 127.0.0.1:7447, in ROS 2\n"
    "ROS_DOMAIN_ID=7 rgw ros2-bridge --namespace r1 --connect tcp/127.0.0.1:7448",
    "list": "rgw list                        # every endpoint of the document, with twins\n"
    "rgw list --json | jq '.[] | select(.kind==\"srv\") | .name'",
    "info": "rgw info                        # what the gateway on 127.0.0.1:7447 serves",
    "echo": "rgw echo /feedback/joint        # decoded, as JSON\n"
    "rgw echo /feedback/joint --hz   # rate statistics, like `ros2 topic hz`\n"
    "rgw echo _gateway/events        # why commands were refused",
    "pub": 'rgw pub /control/joint_position \'{"name": ["NECK1"], "position": [0.3]}\'\n'
    'rgw pub /control/cmd_vel \'{"linear": {"x": 0.2}}\' --rate 10',
    "call": "rgw call /map_manager/get_map_list\n"
    'rgw call /control/set_property \'{"property_type": "SpeedRatio", '
    '"value": "0.5"}\'',
    "action": "rgw action /supervisor/change_system_mode "
    '\'{"target_mode": {"mode": 3, "mode_name": "MAPPING"}}\'\n'
    "(feedback is printed as it comes; Ctrl-C cancels the goal)",
    "schema": "rgw schema sensor_msgs/msg/JointState\n"
    "rgw schema MoveRobot_Goal\n"
    "rgw schema --all --out docs/schema   # one JSON Schema file per type",
}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rgw",
        description="robot-gateway: the robot's V0.4.0 interface over Zenoh.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  rgw serve\n  rgw list\n  rgw echo /feedback/joint --hz\n"
        "run `rgw COMMAND --help` for each command's examples.",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    sub = p.add_subparsers(dest="command", required=True)

    def cmd(name: str, help_: str) -> argparse.ArgumentParser:
        return sub.add_parser(
            name,
            help=help_,
            description=help_,
            epilog="examples:\n  " + EXAMPLES[name].replace("\n", "\n  "),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )

    def client_opts(c: argparse.ArgumentParser) -> None:
        c.add_argument(
            "--connect",
            "-e",
            action="append",
            default=None,
            metavar="LOCATOR",
            help="gateway endpoint (default tcp/127.0.0.1:7447)",
        )
        c.add_argument("--namespace", "-n", default="", help="robot namespace")
        c.add_argument(
            "--timeout",
            type=float,
            default=10.0,
            help="seconds to wait for the gateway and replies",
        )
        c.add_argument("--zenoh-config", default=None, metavar="FILE")

    def serve_opts(s: argparse.ArgumentParser) -> None:
        s.add_argument(
            "--names",
            choices=("sim", "plain"),
            default=None,
            help="serve the sim twins of sections 1-3 (sim) or the plain names "
            "throughout (plain); default sim for a simulator, else plain",
        )
        s.add_argument("--namespace", default="", help="prefix of every key, e.g. r1")
        s.add_argument(
            "--listen",
            action="append",
            default=None,
            metavar="LOCATOR",
            help="where to listen (default tcp/127.0.0.1:7447)",
        )
        s.add_argument(
            "--connect",
            action="append",
            default=[],
            metavar="LOCATOR",
            help="a router or peer to connect to",
        )
        s.add_argument(
            "--zenoh-config",
            default=None,
            metavar="FILE",
            help="a Zenoh configuration file (access control, TLS, ...)",
        )
        s.add_argument(
            "--encoding",
            choices=("msgpack", "json"),
            default="msgpack",
            help="encoding of what the gateway publishes and replies by default",
        )
        s.add_argument(
            "--state-dir",
            default=None,
            metavar="DIR",
            help="where the gateway keeps its state (start-up mode)",
        )

    sv = cmd("serve", "run the gateway on a backend")
    sv.add_argument(
        "--backend", default="none", help="what the gateway drives: none (default) or mujoco"
    )
    serve_opts(sv)
    sim = cmd("sim", "run the gateway on the embedded MuJoCo simulation")
    serve_opts(sim)
    sim.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per wall second (default 1; 0: as fast as possible)",
    )
    sim.add_argument(
        "--joint-rate",
        type=float,
        default=200.0,
        help="Hz of /feedback/joint (default 200, up to 1000)",
    )
    sim.add_argument(
        "--scene",
        choices=("room", "grasp"),
        default="room",
        help="the world: room (default), or grasp (a box by the right hand)",
    )
    sim.add_argument(
        "--end-effector",
        default="hands",
        metavar="TOOLS",
        help="hands (default), grippers, or per arm: left=hand,right=gripper",
    )
    sim.add_argument(
        "--state-rate",
        type=float,
        default=50.0,
        help="Hz of /feedback/robot_server_state (default 50)",
    )

    rb = cmd("ros2-bridge", "serve the gateway's endpoints on ROS 2 (needs the ros2 extra)")
    client_opts(rb)

    ls = cmd("list", "list every endpoint of the interface (no gateway needed)")
    ls.add_argument("--json", action="store_true", help="as JSON")

    client_opts(cmd("info", "show what a running gateway serves"))

    e = cmd("echo", "print the messages of a topic")
    e.add_argument("name", help="topic name (plain or sim twin) or a raw key")
    e.add_argument("--hz", action="store_true", help="print rate statistics instead")
    e.add_argument("--window", type=int, default=1000, help="samples in the --hz window")
    e.add_argument("--count", type=int, default=0, help="stop after N messages")
    client_opts(e)

    pu = cmd("pub", "publish a command (checked before it is sent)")
    pu.add_argument("name")
    pu.add_argument("message", help="the message as JSON")
    pu.add_argument("--rate", type=float, default=0.0, help="repeat at HZ until Ctrl-C")
    pu.add_argument("--count", type=int, default=0, help="with --rate, stop after N")
    client_opts(pu)

    c = cmd("call", "call a service")
    c.add_argument("name")
    c.add_argument("request", nargs="?", default="{}", help="the request as JSON")
    client_opts(c)

    a = cmd("action", "send an action goal, print feedback and the result")
    a.add_argument("name")
    a.add_argument("goal", help="the goal as JSON")
    client_opts(a)

    sc = cmd("schema", "print the JSON Schema of a type")
    sc.add_argument("type", nargs="?", help="ROS type (pkg/msg/Name) or Struct name")
    sc.add_argument("--all", action="store_true", help="every type of the interface")
    sc.add_argument("--out", default=None, metavar="DIR", help="with --all, write files here")
    return p


def _print(obj: Any) -> None:
    print(
        json.dumps(msgspec.to_builtins(obj, enc_hook=repr), indent=2, ensure_ascii=False),
        flush=True,
    )


def _connect(args: argparse.Namespace) -> Any:
    from gateway.client import connect

    return connect(
        args.connect or ["tcp/127.0.0.1:7447"],
        namespace=args.namespace,
        timeout=args.timeout,
        config_file=args.zenoh_config,
    )


def _load(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise SystemExit(f"rgw: not valid JSON: {e}") from None


# --- commands -------------------------------------------------------------------------


def cmd_serve(args: argparse.Namespace) -> int:
    from backends import BACKENDS
    from gateway.server import Gateway

    if args.command == "sim":
        from backends.sim import SimBackend

        try:
            backend: Any = SimBackend(
                speed=args.speed,
                joint_rate=args.joint_rate,
                state_rate=args.state_rate,
                scene=args.scene,
                end_effector=args.end_effector,
            )
        except ValueError as e:
            raise SystemExit(f"rgw sim: {e}") from None
    elif args.backend not in BACKENDS:
        raise SystemExit(f"rgw: unknown backend {args.backend!r}; known: {', '.join(BACKENDS)}")
    else:
        backend = BACKENDS[args.backend]()
    names: Profile = args.names or ("sim" if backend.clock == "sim" else "plain")
    listen = args.listen or ["tcp/127.0.0.1:7447"]
    gw = Gateway(
        backend,
        names=names,
        namespace=args.namespace,
        listen=listen,
        connect=args.connect,
        config_file=args.zenoh_config,
        output_format=args.encoding,
        state_dir=Path(args.state_dir) if args.state_dir else None,
    )
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(
        f"robot-gateway: backend {backend.name}, names {names}, listening on "
        f"{', '.join(listen)}" + (f", namespace {args.namespace}" if args.namespace else ""),
        flush=True,
    )
    try:
        stop.wait()
    finally:
        gw.close()
    return 0


def cmd_ros2_bridge(args: argparse.Namespace) -> int:
    try:
        from gateway.ros2.bridge import Bridge
    except ImportError as e:
        raise SystemExit(
            f'rgw ros2-bridge: rclpy is not installed ({e}); pip install -e ".[ros2]"'
        ) from None
    bridge = Bridge(
        args.connect or ["tcp/127.0.0.1:7447"], namespace=args.namespace, timeout=args.timeout
    )
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(
        f"robot-gateway ROS 2 bridge: {len(bridge.served)} endpoints bridged, "
        f"{len(bridge.skipped)} not (interface packages not built)",
        flush=True,
    )
    for name, why in sorted(bridge.skipped.items()):
        print(f"  not bridged: {name}: {why}", flush=True)
    thread = bridge.start()
    try:
        stop.wait()
    finally:
        bridge.close()
        thread.join(timeout=2)
    return 0


def catalog_rows() -> list[dict[str, Any]]:
    rows = []
    for e in ENDPOINTS:
        for n in e.names():
            rows.append(
                {
                    "name": n,
                    "kind": e.kind,
                    "type": e.type,
                    "twin_of": e.name if n != e.name else "",
                    "section": e.section,
                    "since": e.since,
                    "summary": e.summary,
                    "aliases": list(e.aliases) if n == e.name else [],
                }
            )
    return rows


def cmd_list(args: argparse.Namespace) -> int:
    rows = catalog_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    w = max(len(r["name"]) for r in rows)
    wt = max(len(r["type"]) for r in rows)
    print(f"{'NAME':<{w}}  KIND  {'TYPE':<{wt}}  SINCE")
    for r in rows:
        print(f"{r['name']:<{w}}  {r['kind']:<4}  {r['type']:<{wt}}  {r['since']}")
    print(
        f"\n{len(rows)} names ({len(ENDPOINTS)} endpoints and "
        f"{len(rows) - len(ENDPOINTS)} simulation twins)"
    )
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    with _connect(args) as robot:
        _print(robot.info)
    return 0


def _topic_type(name: str) -> type[msgspec.Struct] | None:
    from schemas import message_type

    if name.strip("/").endswith("_gateway/events"):
        return Event
    if name.strip("/") in ("clock",):
        return MESSAGES["rosgraph_msgs/msg/Clock"]
    e = BY_NAME.get(name if name.startswith("/") else "/" + name)
    return message_type(e) if e is not None and e.kind in ("pub", "sub") else None


class Rate:
    """``ros2 topic hz``-style statistics over a window of arrival intervals."""

    def __init__(self, window: int) -> None:
        self.times: deque[float] = deque(maxlen=window + 1)
        self.lock = threading.Lock()

    def tick(self) -> None:
        with self.lock:
            self.times.append(time.monotonic())

    def report(self) -> str | None:
        with self.lock:
            t = list(self.times)
        if len(t) < 2:
            return None
        d = [b - a for a, b in itertools.pairwise(t)]
        mean = statistics.fmean(d)
        sd = statistics.pstdev(d)
        return (
            f"average rate: {1 / mean:.3f}\n\tmin: {min(d):.3f}s max: {max(d):.3f}s "
            f"std dev: {sd:.5f}s window: {len(d) + 1}"
        )


def cmd_echo(args: argparse.Namespace) -> int:
    from gateway.transport import CODEC, format_of
    from gateway.transport.node import _bytes

    with _connect(args) as robot:
        name = args.name
        type_ = _topic_type(name)
        if type_ is not None and name in BY_NAME:
            key = robot.node.key(robot.resolve(name)[0])
        else:
            key = robot.node.key(name)
        done = threading.Event()
        count = [0]
        rate = Rate(args.window)

        def on(sample: Any) -> None:
            body = _bytes(sample.payload)
            count[0] += 1
            if args.hz:
                rate.tick()
            else:
                fmt = format_of(str(sample.encoding), body)
                try:
                    if type_ is not None:
                        _print(CODEC.decode(body, type_, fmt))
                    else:
                        _print(
                            msgspec.json.decode(body)
                            if fmt == "json"
                            else msgspec.msgpack.decode(body)
                        )
                except Exception as err:
                    print(f"# undecodable sample on {sample.key_expr}: {err}", file=sys.stderr)
                print("---", flush=True)
            if args.count and count[0] >= args.count:
                done.set()

        sub = robot.node.session.declare_subscriber(key, on)
        signal.signal(signal.SIGINT, lambda *_: done.set())
        try:
            while not done.wait(1.0):
                if args.hz:
                    r = rate.report()
                    print(r if r else "no new messages", flush=True)
        finally:
            sub.undeclare()
    return 0


def cmd_pub(args: argparse.Namespace) -> int:
    msg = _load(args.message)
    with _connect(args) as robot:
        try:
            robot.publish(args.name, msg)
        except (ValueError, KeyError) as e:
            raise SystemExit(f"rgw: {e}") from None
        if args.rate <= 0:
            return 0
        stop = threading.Event()
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        n = 1
        period = 1.0 / args.rate
        next_t = time.monotonic() + period
        while not stop.is_set() and not (args.count and n >= args.count):
            stop.wait(max(0.0, next_t - time.monotonic()))
            if stop.is_set():
                break
            robot.publish(args.name, msg)
            n += 1
            next_t += period
        print(f"published {n} messages", file=sys.stderr)
    return 0


def cmd_call(args: argparse.Namespace) -> int:
    from gateway.transport import ServiceError

    with _connect(args) as robot:
        try:
            _print(robot.call(args.name, _load(args.request), timeout=args.timeout))
        except ServiceError as e:
            print(
                json.dumps({"code": e.code, "message": e.message, "field": e.field}),
                file=sys.stderr,
            )
            return 1
        except (ValueError, KeyError) as e:
            raise SystemExit(f"rgw: {e}") from None
    return 0


def cmd_action(args: argparse.Namespace) -> int:
    from gateway.transport import GoalRejected

    with _connect(args) as robot:
        out = threading.Lock()  # feedback comes on Zenoh's thread: keep lines whole
        # Feedback may overtake the reply to send_goal: it waits until "accepted" is out.
        held: list[str] | None = []

        def feedback(fb: Any) -> None:
            line = "feedback: " + json.dumps(msgspec.to_builtins(fb)) + "\n"
            with out:
                if held is not None:
                    held.append(line)
                else:
                    sys.stdout.write(line)
                    sys.stdout.flush()

        interrupted = threading.Event()
        try:
            goal = robot.send_goal(
                args.name, _load(args.goal), on_feedback=feedback, timeout=args.timeout
            )
        except GoalRejected as e:
            print(f"goal rejected: {e}", file=sys.stderr)
            return 1
        except (ValueError, KeyError) as e:
            raise SystemExit(f"rgw: {e}") from None
        signal.signal(signal.SIGINT, lambda *_: interrupted.set())
        with out:
            sys.stdout.write(f"goal accepted: {goal.goal_id}\n" + "".join(held or []))
            sys.stdout.flush()
            held = None
        # The result is awaited on a thread: a blocked Zenoh query would hold Ctrl-C back
        # until the goal ends, and Ctrl-C must cancel it now.
        box: dict[str, Any] = {}
        done = threading.Event()

        def wait_result() -> None:
            try:
                box["res"] = goal.result()
            except Exception as e:
                box["err"] = e
            done.set()

        threading.Thread(target=wait_result, daemon=True).start()
        canceled = False
        while not done.wait(0.05):
            if interrupted.is_set() and not canceled:
                print("canceling...", file=sys.stderr, flush=True)
                goal.cancel(timeout=args.timeout)
                canceled = True
        if "err" in box:
            raise box["err"]
        res = box["res"]
        from schemas import STATUS_NAMES

        with out:
            print(f"status: {STATUS_NAMES.get(res.status, res.status)}")
            _print(res.result)
        return 0 if res.status == 4 else 1


def all_types() -> dict[str, type[msgspec.Struct]]:
    """Every type of the interface by its ROS name (services and actions split into
    their parts: ``pkg/srv/Name_Request``) plus the command variants."""
    out: dict[str, type[msgspec.Struct]] = dict(MESSAGES)
    for n, s in SERVICES.items():
        out[f"{n}_Request"], out[f"{n}_Response"] = s.Request, s.Response
    for n, a in ACTIONS.items():
        out[f"{n}_Goal"], out[f"{n}_Result"], out[f"{n}_Feedback"] = a.Goal, a.Result, a.Feedback
    for e in ENDPOINTS:
        if e.command:
            out[f"robot_gateway/command/{e.command}"] = STRUCTS[e.command]
    return out


def cmd_schema(args: argparse.Namespace) -> int:
    if args.all:
        types = all_types()
        if args.out:
            out = Path(args.out)
            out.mkdir(parents=True, exist_ok=True)
            for n, t in sorted(types.items()):
                (out / (n.replace("/", ".") + ".json")).write_text(
                    json.dumps(msgspec.json.schema(t), indent=2, sort_keys=True) + "\n"
                )
            print(f"wrote {len(types)} schemas to {out}")
        else:
            print(
                json.dumps(
                    {n: msgspec.json.schema(t) for n, t in sorted(types.items())},
                    indent=2,
                    sort_keys=True,
                )
            )
        return 0
    if not args.type:
        raise SystemExit("rgw schema: give a TYPE or --all")
    types = all_types()
    try:
        t = types[args.type] if args.type in types else type_of(args.type)
    except KeyError:
        raise SystemExit(f"rgw schema: unknown type {args.type!r}") from None
    print(json.dumps(msgspec.json.schema(t), indent=2, sort_keys=True))
    return 0


COMMANDS = {
    "serve": cmd_serve,
    "sim": cmd_serve,
    "ros2-bridge": cmd_ros2_bridge,
    "list": cmd_list,
    "info": cmd_info,
    "echo": cmd_echo,
    "pub": cmd_pub,
    "call": cmd_call,
    "action": cmd_action,
    "schema": cmd_schema,
}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return COMMANDS[args.command](args)
    except ConnectionError as e:
        print(f"rgw: {e}", file=sys.stderr)
        return 2
    except TimeoutError as e:
        print(f"rgw: {e}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
