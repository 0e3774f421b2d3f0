"""``rgw record`` and ``rgw play``: a gateway's topics into MCAP and back."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from .common import Subparsers, client_options, command, connect
from .exitcodes import FAILED, NO_GATEWAY, USAGE, CliError
from .extras import require

RECORD_EXAMPLES = """
rgw record -o run.mcap                   # every topic but the cameras
rgw record /feedback/joint /control/move_robot -o arm.mcap --duration 60
rgw record '/camera/*' -o cams.mcap --overwrite   # cameras only when named
"""
PLAY_EXAMPLES = """
rgw play run.mcap                 # into namespace 'replay', in recorded time
rgw play run.mcap --rate 5        # five times faster
rgw play run.mcap --step 0.1      # 0.1 s of the recording per Enter
rgw play --info run.mcap          # what the file holds
"""


def register(sub: Subparsers) -> None:
    r = command(
        sub,
        "record",
        "record topics (actions' feedback and status too) into an MCAP file",
        RECORD_EXAMPLES,
    )
    r.add_argument(
        "names",
        nargs="*",
        metavar="NAME",
        help="topics, actions or patterns (default: every topic but the cameras)",
    )
    r.add_argument(
        "-o", "--output", default=None, metavar="FILE", help="the file (default rgw-DATE.mcap)"
    )
    r.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    r.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds of the robot's clock, not the wall's: for `rgw sim` "
        "simulated seconds, which take longer on a slow machine (the progress says both; "
        "default: until Ctrl-C)",
    )
    r.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    client_options(r)
    r.set_defaults(func=cmd_record)

    p = command(
        sub,
        "play",
        "publish an MCAP recording again (into namespace 'replay' by default)",
        PLAY_EXAMPLES,
    )
    # optional here so that `--step FILE` and `--topics A B FILE` keep FILE (see
    # _file_given); a missing one is refused by name
    p.add_argument("file", metavar="FILE", nargs="?", default=None)
    p.add_argument("--info", action="store_true", help="print what the file holds and exit")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    p.add_argument(
        "--step",
        type=_step,
        nargs="?",
        const=0.0,
        default=None,
        metavar="S",
        help="play step by step on Enter: one message, or S recorded seconds a step",
    )
    p.add_argument(
        "--namespace",
        "-n",
        default="replay",
        help="where to publish (default 'replay'; refused where a gateway is alive)",
    )
    p.add_argument(
        "--commands",
        action="store_true",
        help="replay command topics too (never by default)",
    )
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC", help="only these")
    p.add_argument(
        "--connect",
        "-e",
        action="append",
        default=None,
        metavar="LOCATOR",
        help="a gateway or router to publish through (default tcp/127.0.0.1:7447, "
        "else listen there)",
    )
    p.add_argument("--listen", action="append", default=None, metavar="LOCATOR")
    p.add_argument("--encoding", choices=("msgpack", "json"), default=None)
    p.add_argument("--zenoh-config", default=None, metavar="FILE")
    p.set_defaults(func=cmd_play)


#: Seconds between progress lines when stderr is not a terminal.
PIPE_PROGRESS = 5.0


def _human(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} GB"


def cmd_record(args: argparse.Namespace) -> int:
    require("record")
    from rich.console import Console

    from gateway.record import FileExists, Recorder, RecordingFile, UnknownName, select

    out = Path(args.output or time.strftime("rgw-%Y%m%d-%H%M%S.mcap"))
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration must be > 0 seconds, got {args.duration}")
    if out.is_dir():
        raise CliError(f"{out} is a folder; give a file name")
    if out.exists() and not args.overwrite:  # before anything else: nothing is touched
        raise CliError(f"{out} exists; use --overwrite to replace it")
    with connect(args) as robot:
        try:
            channels = select(robot.info, list(args.names))
        except UnknownName as e:
            raise CliError(str(e)) from None
        try:
            f = RecordingFile(out, overwrite=args.overwrite, compression=args.compression)
        except (FileExists, OSError) as e:
            raise CliError(str(e)) from None
        rec = Recorder(
            robot.node.session,
            robot.info,
            channels,
            f,
            duration=args.duration,
            extra_metadata={"command": " ".join(["rgw", *sys.argv[1:]])},
        )
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        console = Console(stderr=True)
        try:
            rec.start()
        except TimeoutError as e:
            rec.stop()
            f.path.unlink(missing_ok=True)
            raise CliError(str(e), FAILED) from None
        print(
            f"recording {len(channels)} topics into {out} (Ctrl-C stops)",
            file=sys.stderr,
            flush=True,
        )

        t0 = time.monotonic()

        def line() -> str:
            s = rec.stats
            drop = f", {s.dropped} dropped" if s.dropped else ""
            of = f" of {args.duration:g}" if args.duration is not None else ""
            return (
                f"{s.messages:,} messages, {_human(s.data_bytes)} of data, "
                f"{_human(s.file_bytes)} on disk, {s.seconds:.1f}{of} s of robot time "
                f"in {time.monotonic() - t0:.0f} s, {len(s.per_topic)} topics{drop}"
            )

        if console.is_terminal:
            with console.status(line()) as status:
                while not stop.wait(0.25) and not rec.wait(0):
                    status.update(line())
        else:  # a pipe or a log: a line now and then, so that it is seen to progress
            next_line = time.monotonic() + 1.0  # the first after a second
            while not stop.wait(0.25) and not rec.wait(0):
                if time.monotonic() >= next_line:
                    print(f"recording: {line()}", file=sys.stderr, flush=True)
                    next_line += PIPE_PROGRESS
        stats = rec.stop()
    print(f"recorded {line()} into {out}", file=sys.stderr, flush=True)
    rates = {e.name: e.rate for e in robot.info.endpoints if e.rate > 0}
    for topic, (n, expected) in sorted(stats.missing(rates).items()):
        here = stats.dropped_per_topic.get(topic, 0)
        mine = f"; {here:,} of them dropped here" if here else ""
        print(
            f"rgw record: {topic}: {n:,} of {expected:,} at {rates[topic]:g} Hz over its "
            f"span, {expected - n:,} missing ({100 * (expected - n) / expected:.1f} %){mine}",
            file=sys.stderr,
        )
    if stats.undecodable:
        print(
            f"rgw record: {stats.undecodable} samples were not MessagePack or JSON", file=sys.stderr
        )
    if rec.error:
        print(f"rgw record: {rec.error}", file=sys.stderr)
        return NO_GATEWAY if rec.lost else FAILED
    return 0


def _open_node(args: argparse.Namespace, fmt: Any) -> Any:
    import zenoh

    from gateway.transport import Node

    if args.connect or args.listen or args.zenoh_config:
        return Node.open(
            mode="peer" if args.listen else "client",
            connect=args.connect or (),
            listen=args.listen or (),
            config_file=args.zenoh_config,
            namespace=args.namespace,
            output_format=fmt,
        )
    try:
        return Node.open(
            mode="client",
            connect=["tcp/127.0.0.1:7447"],
            namespace=args.namespace,
            output_format=fmt,
        )
    except zenoh.ZError:  # nothing there: be the place viewers connect to
        print(
            "rgw play: no gateway or router on tcp/127.0.0.1:7447; listening there",
            file=sys.stderr,
        )
        return Node.open(
            mode="peer", listen=["tcp/127.0.0.1:7447"], namespace=args.namespace, output_format=fmt
        )


def _step(text: str) -> float | str:
    """``--step``'s value: seconds, or (not a number) the FILE that followed a bare
    ``--step``, which argparse would otherwise take for its value."""
    try:
        return float(text)
    except ValueError:
        return text


def _file_given(args: argparse.Namespace) -> str:
    """FILE, wherever argparse put it: ``--step FILE`` gave it to ``--step`` and
    ``--topics A B FILE`` to ``--topics`` (both take an optional or open-ended list)."""
    if isinstance(args.step, str):
        if args.file is not None:
            raise CliError(f"--step: {args.step!r} is not a number of seconds")
        args.file, args.step = args.step, 0.0
    if args.file is None and args.topics:
        last = args.topics[-1]
        if last.endswith(".mcap") or Path(last).is_file():
            args.file, args.topics = last, args.topics[:-1] or None
    if args.file is None:
        raise CliError("give the recording to play: rgw play FILE")
    return str(args.file)


def cmd_play(args: argparse.Namespace) -> int:
    require("record")
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from gateway.record import DEFAULT_NAMESPACE, NotMcap, Player, Refused, file_info
    from gateway.transport.keys import check_namespace

    path = Path(_file_given(args))
    try:
        info = file_info(path)
    except FileNotFoundError:
        raise CliError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise CliError(f"{path} is a folder, not an MCAP file") from None
    except NotMcap as e:
        raise CliError(str(e)) from None
    except OSError as e:
        raise CliError(f"{path}: {e.strerror or e}", FAILED) from None
    if args.info:
        print(info.render())
        return 0 if info.complete else FAILED
    if not info.messages:
        raise CliError(
            f"{path} holds no messages" + (f" ({info.problem})" if info.problem else ""), FAILED
        )
    if not args.rate > 0:
        raise CliError(f"--rate must be > 0, got {args.rate}")
    if args.step is not None and args.step < 0:
        raise CliError(f"--step must be >= 0 seconds, got {args.step}")
    try:
        check_namespace(args.namespace)
    except ValueError as e:
        raise CliError(str(e)) from None
    if args.topics:
        unknown = [t for t in args.topics if t not in info.topics]
        if unknown:
            raise CliError(
                f"not in the file: {', '.join(unknown)}; it has " + ", ".join(sorted(info.topics))
            )
    if not info.complete:
        print(
            f"rgw play: {path} ends early ({info.problem}); playing what is readable",
            file=sys.stderr,
        )
    fmt = args.encoding or ("json" if "json" in info.metadata.get("encoding", "") else "msgpack")
    console = Console(stderr=True)

    def step_input() -> bool:
        console.print("[Enter] next step, q and Enter to quit", end="")
        line = sys.stdin.readline()
        return bool(line) and line.strip().lower() not in ("q", "quit")

    with _open_node(args, fmt) as node:
        player = Player(
            node,
            info,
            rate=args.rate,
            step=args.step,
            commands=args.commands,
            topics=args.topics,
            step_input=step_input,
        )
        try:
            player.check_target()
        except Refused as e:
            raise CliError(str(e), USAGE) from None
        where = f"namespace {node.namespace!r}" if node.namespace else "the root namespace"
        if player.live_robot:
            print(
                f"rgw play: {player.live_robot} serves {where}: sending its commands only",
                file=sys.stderr,
            )
        elif args.namespace == DEFAULT_NAMESPACE:
            print(
                f"rgw play: playing into {where} (rgw echo -n {node.namespace} ...)",
                file=sys.stderr,
            )
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        progress = Progress(
            TextColumn("[bold]play"),
            BarColumn(),
            TextColumn("{task.completed:.1f}/{task.total:.1f} s"),
            TextColumn("{task.fields[msgs]:,} messages"),
            TimeRemainingColumn(),
            console=console,
            disable=args.step is not None or not console.is_terminal,
        )
        with progress:
            task = progress.add_task("play", total=max(info.duration, 1e-9), msgs=0)

            piped = args.step is None and not console.is_terminal
            next_line = [time.monotonic() + 1.0]

            def on_progress(st: Any) -> None:
                progress.update(task, completed=st.position, msgs=st.messages)
                if piped and time.monotonic() >= next_line[0]:  # a pipe or a log: a line
                    next_line[0] = time.monotonic() + PIPE_PROGRESS  # now and then
                    print(
                        f"playing: {st.position:.1f} of {info.duration:.1f} s of the "
                        f"recording, {st.messages:,} messages",
                        file=sys.stderr,
                        flush=True,
                    )

            player.on_progress = on_progress
            stats = player.run(stop)
    skipped = (
        f"; {stats.skipped_commands} command messages not replayed (--commands)"
        if stats.skipped_commands
        else ""
    )
    print(
        f"played {stats.messages:,} messages on {len(stats.per_topic)} topics, "
        f"{stats.position:.1f} s of the recording{skipped}{stats.skipped_text()}",
        file=sys.stderr,
    )
    if not stats.complete:
        print(f"rgw play: the file ends early: {stats.problem}", file=sys.stderr)
        return FAILED
    return 0
