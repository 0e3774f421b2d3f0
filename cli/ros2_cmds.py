"""``rgw ros2-interfaces``: build the robot's ROS 2 interface packages (code in
``gateway/ros2/build.py``, imported when the command runs)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Final

from .common import Subparsers, command

EXAMPLES: Final = (
    "rgw ros2-interfaces install          # build and install into this environment\n"
    "rgw ros2-interfaces install --force  # rebuild even if current\n"
    "rgw ros2-interfaces status"
)


def register(sub: Subparsers) -> None:
    p = command(sub, "ros2-interfaces", "build the robot's ROS 2 interface packages", EXAMPLES)
    p.add_argument("action", choices=("install", "status"), help="what to do")
    p.add_argument("--prefix", type=Path, default=None, help="install prefix (default: sys.prefix)")
    p.add_argument("--force", action="store_true", help="rebuild packages that are current")
    p.add_argument("-j", "--jobs", type=int, default=None, help="parallel compile jobs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gateway.ros2.build import BuildError, install, status

    if args.action == "status":
        for pkg, state in status(args.prefix).items():
            print(f"{pkg}: {state}")
        return 0 if set(status(args.prefix).values()) <= {"current", "provided"} else 1
    try:
        install(args.prefix, force=args.force, jobs=args.jobs)
    except BuildError as e:
        print(f"rgw ros2-interfaces: {e}", file=sys.stderr)
        return 1
    return 0
