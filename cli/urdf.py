"""``rgw urdf``: the robot's URDF, generated from its one description."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from .common import Subparsers, command
from .exitcodes import FAILED, OK, CliError
from .extras import require

EXAMPLES = """
rgw urdf > robot.urdf                      # hands on both wrists
rgw urdf --end-effector grippers -o robot.urdf
rgw urdf --end-effector left=hand,right=gripper -o robot.urdf --overwrite
"""


def register(sub: Subparsers) -> None:
    u = command(sub, "urdf", "write the robot's URDF (joints, limits, inertias, frames)", EXAMPLES)
    u.add_argument(
        "-o", "--output", default=None, metavar="FILE", help="write here (default: stdout)"
    )
    u.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    u.add_argument(
        "--end-effector",
        default="hands",
        metavar="TOOLS",
        help="hands (default), grippers, or per arm: left=hand,right=gripper",
    )
    u.set_defaults(func=cmd_urdf)


def cmd_urdf(args: argparse.Namespace) -> int:
    require("sim", ("mujoco",))  # the URDF's inertias come from MuJoCo's compiled model
    from gateway.robot.parts import parse_end_effector
    from gateway.robot.urdf import urdf

    try:
        tools = parse_end_effector(args.end_effector)
    except ValueError as e:
        raise CliError(str(e)) from None
    if args.output is None:
        sys.stdout.write(urdf(tools))
        return OK
    out = Path(args.output)
    if out.is_dir():
        raise CliError(f"{out} is a folder; give a file name")
    if out.exists() and not args.overwrite:
        raise CliError(f"{out} exists; use --overwrite to replace it")
    text = urdf(tools)
    try:  # atomically: a reader never sees half a file
        fd, tmp = tempfile.mkstemp(dir=out.parent or Path("."), prefix=f".{out.name}.")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, out)
    except OSError as e:
        raise CliError(f"cannot write {out}: {e.strerror or e}", FAILED) from None
    print(f"wrote {out} ({len(text):,} bytes)", file=sys.stderr)
    return OK
