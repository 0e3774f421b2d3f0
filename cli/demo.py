"""``rgw demo``: demonstrations into LeRobot datasets (docs/lerobot.md): ``script`` (a
scripted demonstrator in the simulator), ``record`` (episodes of a running robot),
``from-mcap`` (a recording converted)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from .common import Subparsers, client_options, command, connect
from .exitcodes import FAILED, USAGE, CliError
from .extras import require

DEMO_EXAMPLES = """
rgw demo script grasp grasp-demos --episodes 50    # rgw sim --scene grasp --end-effector grippers
rgw demo record demos --task "pick up the box" --cameras left_eye,camera_r
rgw demo from-mcap run.mcap demos --task "pick up the box"
"""


def _cameras(text: str) -> list[str]:
    return [c.strip() for c in text.split(",") if c.strip()]


def register(sub: Subparsers) -> None:
    d = command(sub, "demo", "record demonstrations as LeRobot datasets (v3.0)", DEMO_EXAMPLES)
    demos = d.add_subparsers(dest="demo_command", required=True, metavar="COMMAND")
    s = demos.add_parser(
        "script",
        help="a scripted demonstrator in the simulator: grasp (rgw sim --scene grasp)",
        description="record episodes of a scripted demonstrator: for grasp, reach the box, "
        "grasp it with the right gripper, lift it, put it back, with the box moved "
        "(_sim/place_box) before each episode",
    )
    s.add_argument("scene", choices=("grasp",))
    s.add_argument("output", nargs="?", default="grasp-demos", metavar="OUT")
    s.add_argument("--episodes", type=int, default=10)
    s.add_argument("--seed", type=int, default=0, help="the box poses' seed")
    s.add_argument("--fps", type=int, default=30)
    s.add_argument("--cameras", default="", metavar="NAMES", help="e.g. left_eye,camera_r")
    client_options(s)
    s.set_defaults(func=cmd_script)

    r = demos.add_parser(
        "record",
        help="record episodes of the robot as someone drives it (keys: Enter starts and "
        "saves, d discards, q quits)",
        description="record episodes of a running robot: the state, the commanded targets "
        "seen on the command topics as the action, the cameras; Enter starts an episode and "
        "Enter again saves it, d discards it, q or Ctrl-C quits (an unsaved episode is "
        "discarded). Without a terminal, --duration records --episodes back to back.",
    )
    r.add_argument("output", metavar="OUT")
    r.add_argument("--task", required=True, help="the task the episodes show")
    r.add_argument("--fps", type=int, default=30)
    r.add_argument("--cameras", default="", metavar="NAMES", help="e.g. left_eye,camera_r")
    r.add_argument("--end-effector", choices=("grippers", "hands"), default="grippers")
    r.add_argument(
        "--duration", type=float, default=None, metavar="S",
        help="each episode's length in seconds of the robot's clock (no keys needed)",
    )  # fmt: skip
    r.add_argument("--episodes", type=int, default=1, help="with --duration: how many")
    client_options(r)
    r.set_defaults(func=cmd_record)

    m = demos.add_parser(
        "from-mcap",
        help="convert an rgw record recording into a LeRobot dataset episode",
        description="convert a recording (rgw record) into one episode: frames every 1/fps "
        "of the recorded robot clock, the state from the feedback topics, the action from "
        "the recorded command topics (the state where none was sent), cameras if recorded",
    )
    m.add_argument("file", metavar="FILE.mcap")
    m.add_argument("output", metavar="OUT")
    m.add_argument("--task", required=True)
    m.add_argument("--fps", type=int, default=30)
    m.add_argument("--cameras", default="", metavar="NAMES")
    m.add_argument("--end-effector", choices=("grippers", "hands"), default="grippers")
    m.set_defaults(func=cmd_from_mcap)


def cmd_script(args: argparse.Namespace) -> int:
    require("demo")
    require("sim", ("pinocchio",))
    from gateway.demo import Dataset, DatasetError
    from gateway.demo.grasp import BoxPose, demonstrate
    from gateway.demo.layout import LayoutError
    from gateway.demo.observer import Observer
    from gateway.demo.rollout import Outcome

    if not 1 <= args.episodes <= 100_000:
        raise CliError(f"--episodes must be 1-100000, got {args.episodes}", USAGE)
    if not 1 <= args.fps <= 200:
        raise CliError(f"--fps must be 1-200, got {args.fps}", USAGE)
    stop = threading.Event()
    with connect(args, stop_on_loss=True) as robot:
        try:
            probe = Observer(robot, "grippers", _cameras(args.cameras))
            layout = probe.layout()
            probe.close()
            dataset = Dataset(Path(args.output), layout=layout, fps=args.fps)
        except (LayoutError, DatasetError) as e:
            raise CliError(str(e), USAGE) from None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())

        def report(i: int, box: BoxPose, out: Outcome) -> None:
            kept = "kept" if out.finished else f"discarded: {out.why}"
            print(
                f"episode {i}: box at ({box.x:.3f}, {box.y:.3f}) m, yaw {box.yaw:+.2f} rad, "
                f"{out.frames} frames, {kept}",
                file=sys.stderr,
                flush=True,
            )

        try:
            outs = demonstrate(
                robot, dataset, args.episodes, seed=args.seed, stop=stop, report=report
            )
        finally:
            dataset.close()
    kept = sum(o.finished for o in outs)
    print(
        f"rgw demo: {kept} episodes kept in {args.output} "
        f"({len(dataset.episodes)} in all, {dataset.total_frames} frames)",
        file=sys.stderr,
    )
    return 0 if kept == args.episodes else FAILED


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def cmd_record(args: argparse.Namespace) -> int:
    require("demo")
    from gateway.demo import DatasetError
    from gateway.demo.layout import LayoutError
    from gateway.demo.recorder import DemoRecorder, RecorderError

    if not 1 <= args.fps <= 200:
        raise CliError(f"--fps must be 1-200, got {args.fps}", USAGE)
    if args.duration is not None and not 0 < args.duration <= 86_400:
        raise CliError(f"--duration must be in (0, 86400] s, got {args.duration}", USAGE)
    if args.duration is None and not sys.stdin.isatty():
        raise CliError("no terminal to read keys from: give --duration S", USAGE)
    stop = threading.Event()
    with connect(args) as robot:
        try:
            rec = DemoRecorder(
                robot, Path(args.output), fps=args.fps, end_effector=args.end_effector,
                cameras=_cameras(args.cameras), task=args.task,
                timeout=max(10.0, args.timeout or 10.0),
            )  # fmt: skip
        except (LayoutError, DatasetError) as e:
            raise CliError(str(e), USAGE) from None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        try:
            if args.duration is not None:
                for _ in range(args.episodes):
                    i = rec.start()
                    t_end = rec.observer.now() + args.duration
                    while not stop.is_set() and rec.observer.now() < t_end:
                        stop.wait(0.05)
                    if stop.is_set():
                        rec.discard()
                        _say(f"episode {i} discarded (stopped)")
                        break
                    _say(f"episode {i}: {rec.frames} frames, saved")
                    rec.stop()
            else:
                _keys(rec, stop)
        except RecorderError as e:
            raise CliError(str(e), FAILED) from None
        finally:
            rec.close()
    ds = rec.dataset
    _say(f"rgw demo: {len(ds.episodes)} episodes in {args.output} ({ds.total_frames} frames)")
    return 0


def _keys(rec: object, stop: threading.Event) -> None:
    import os
    import select

    from gateway.demo.recorder import DemoRecorder

    from .teleop import cbreak

    assert isinstance(rec, DemoRecorder)
    _say("Enter: start / save an episode, d: discard it, q: quit")
    fd = sys.stdin.fileno()
    with cbreak():
        while not stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.2)
            if rec.recording:
                sys.stderr.write(f"\r  episode recording: {rec.frames} frames   ")
                sys.stderr.flush()
            if not ready:
                continue
            k = os.read(fd, 1).decode(errors="ignore").lower()
            if k in ("\n", "\r", " "):
                if rec.recording:
                    _say(f"\nepisode {rec.stop()} saved")
                else:
                    _say(f"episode {rec.start()} started")
            elif k == "d" and rec.recording:
                rec.discard()
                _say("\nepisode discarded")
            elif k == "q":
                break
    if rec.recording:
        rec.discard()
        _say("\nthe unsaved episode was discarded")


def cmd_from_mcap(args: argparse.Namespace) -> int:
    require("demo")
    require("record")
    from gateway.demo import DatasetError
    from gateway.demo.from_mcap import ConvertError, convert
    from gateway.demo.layout import LayoutError

    if not 1 <= args.fps <= 200:
        raise CliError(f"--fps must be 1-200, got {args.fps}", USAGE)
    try:
        index, frames = convert(
            Path(args.file), Path(args.output), task=args.task, fps=args.fps,
            end_effector=args.end_effector, cameras=_cameras(args.cameras),
        )  # fmt: skip
    except (ConvertError, LayoutError, DatasetError, OSError) as e:
        raise CliError(str(e), USAGE) from None
    _say(f"rgw demo: episode {index} ({frames} frames) from {args.file} in {args.output}")
    return 0
