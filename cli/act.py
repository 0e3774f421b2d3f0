"""``rgw act run``: a policy drives the robot in the ACT system mode (docs/lerobot.md)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from .common import Subparsers, client_options, command, connect
from .exitcodes import FAILED, REJECTED, USAGE, CliError
from .extras import require

ACT_EXAMPLES = """
rgw act run --policy grasp-demos --episode 3          # replay episode 3 of a dataset
rgw act run --policy mypkg.policies:act --fps 30      # a callable: observation -> chunk
rgw act run --policy outputs/train/act/pretrained_model   # lerobot installed
rgw act run --policy grasp-demos --record runs --task "pick up the box"
"""


def register(sub: Subparsers) -> None:
    a = command(sub, "act", "run a policy in the ACT system mode", ACT_EXAMPLES)
    acts = a.add_subparsers(dest="act_command", required=True, metavar="COMMAND")
    r = acts.add_parser(
        "run",
        help="run a policy: observation -> action chunk, temporally ensembled (ACT)",
        description="run a policy on the robot, one frame per 1/fps of the robot's clock: "
        "the joints through a WholeBody joint stream (its limits and watchdog apply), the "
        "grippers or hands, the base; refuses outside ACT mode, holds this client's "
        "dead-man token, stops on Ctrl-C, a protective stop or the stream's end",
        epilog="examples:\n  " + ACT_EXAMPLES.strip("\n").replace("\n", "\n  "),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument(
        "--policy",
        required=True,
        metavar="PATH|MODULE:CALLABLE",
        help="a LeRobot dataset (its --episode replayed), a LeRobot pretrained policy "
        "folder (lerobot installed), or MODULE:CALLABLE (MODULE:FACTORY() to call it first)",
    )
    r.add_argument("--episode", type=int, default=0, help="the episode a dataset replays")
    r.add_argument("--fps", type=int, default=30, help="frames per second of robot time")
    r.add_argument("--end-effector", choices=("grippers", "hands"), default="grippers")
    r.add_argument(
        "--cameras", default="", metavar="NAMES", help="cameras the policy sees: left_eye,camera_r"
    )
    r.add_argument("--task", default="", help="the task string the policy is given")
    r.add_argument("--max-frames", type=int, default=None, metavar="N")
    r.add_argument(
        "--record", default=None, metavar="DIR", help="also keep the run as an episode in DIR"
    )
    client_options(r)
    r.set_defaults(func=cmd_act_run)


def cmd_act_run(args: argparse.Namespace) -> int:
    require("demo")
    from gateway.demo import Dataset
    from gateway.demo.actuator import Actuator
    from gateway.demo.layout import LayoutError
    from gateway.demo.observer import Observer
    from gateway.demo.policy import PolicyError, load
    from gateway.demo.rollout import NotActMode, drive, ensembled, require_act_mode

    if not 1 <= args.fps <= 200:
        raise CliError(f"--fps must be 1-200, got {args.fps}", USAGE)
    try:
        policy = load(args.policy, args.episode)
    except PolicyError as e:
        raise CliError(str(e), USAGE) from None
    cameras = [c for c in args.cameras.split(",") if c]
    stop = threading.Event()
    with connect(args, stop_on_loss=True) as robot:
        try:
            require_act_mode(robot)
        except NotActMode as e:
            raise CliError(str(e), REJECTED) from None
        try:
            observer = Observer(robot, args.end_effector, cameras)
            layout = observer.layout()
        except LayoutError as e:
            raise CliError(str(e), USAGE) from None
        fps = getattr(policy, "fps", args.fps)
        if fps != args.fps:
            raise CliError(f"the dataset was recorded at {fps} fps: give --fps {fps}", USAGE)
        names = getattr(policy, "names", None)
        if names is not None and list(names) != list(layout.names):
            raise CliError(
                f"the policy's actions are {len(names)} entries for another layout "
                f"({names[20:]}), the robot's are {len(layout.names)} ({list(layout.names[20:])})",
                USAGE,
            )
        episode = None
        dataset = None
        if args.record:
            dataset = Dataset(Path(args.record), layout=layout, fps=args.fps)
            episode = dataset.episode(args.task or "policy rollout")
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        print(f"rgw act: running {args.policy} at {args.fps} fps (Ctrl-C stops)", file=sys.stderr)
        try:
            with Actuator(robot, layout) as act:
                out = drive(
                    observer,
                    act,
                    ensembled(policy, layout.size),
                    args.fps,
                    task=args.task,
                    episode=episode,
                    max_frames=args.max_frames,
                    stop=stop,
                )
        except PolicyError as e:
            if episode is not None:
                episode.discard()
            raise CliError(str(e), FAILED) from None
        finally:
            observer.close()
        if episode is not None and dataset is not None:
            if episode.frames:
                print(f"rgw act: kept episode {episode.save()} in {args.record}", file=sys.stderr)
            else:
                episode.discard()
    seconds = out.frames / args.fps
    print(
        f"rgw act: {out.frames} frames ({seconds:.1f} s of robot time): {out.why}", file=sys.stderr
    )
    return 0 if out.finished or out.why == "stopped" else FAILED
