"""``rgw teleop``: drive the base from the keyboard, like ROS's teleop_twist_keyboard.

Keys: ``w``/``s`` faster forward/backward, ``a``/``d`` turn left/right, space (or ``k``)
stop, ``q`` quit (Ctrl-C too). The current command goes to ``/control/cmd_vel`` at
``--rate`` Hz whether a key was pressed or not: the base's watchdog stops it shortly
after the last command, so leaving teleop (or losing it) stops the robot. Keys are read
from the terminal in cbreak mode (termios, stdlib); ``--keys`` plays a string of keys
instead, one a period, for scripts and tests.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import sys
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Final

from schemas import BY_NAME

from . import names
from .common import Subparsers, client_options, command, connect
from .exitcodes import OK, USAGE, CliError

if TYPE_CHECKING:
    from gateway.client import Robot

EXAMPLES = """
rgw teleop                      # w/s faster/slower, a/d turn, space stops, q quits
rgw teleop --step 0.05 --max-linear 0.3
rgw teleop --keys "wwww    ss"  # scripted: one key a period (0.1 s), then stop
"""
HELP: Final = "w/s: forward/back  a/d: turn left/right  space: stop  q: quit"


def register(sub: Subparsers) -> None:
    t = command(sub, "teleop", "drive the base from the keyboard (/control/cmd_vel)", EXAMPLES)
    t.add_argument("--rate", type=float, default=10.0, help="commands a second (default 10)")
    t.add_argument("--step", type=float, default=0.1, help="m/s or rad/s a key (default 0.1)")
    t.add_argument("--max-linear", type=float, default=0.5, help="m/s (default 0.5, up to 1)")
    t.add_argument("--max-angular", type=float, default=1.0, help="rad/s (default 1)")
    t.add_argument("--keys", default=None, help="play these keys, one a period, then stop")
    client_options(t)
    t.set_defaults(func=cmd_teleop)


class Drive:
    """The command the keys build, clamped to the limits."""

    def __init__(self, step: float, max_linear: float, max_angular: float) -> None:
        if not 0 < step <= 1 or not 0 < max_linear <= 1 or not 0 < max_angular <= 1:
            raise CliError("--step, --max-linear and --max-angular must be in (0, 1]", USAGE)
        self.step, self.max_v, self.max_w = step, max_linear, max_angular
        self.v = 0.0
        self.w = 0.0

    def key(self, k: str) -> bool:
        """Apply a key; False to quit."""
        if k == "w":
            self.v = min(self.max_v, self.v + self.step)
        elif k == "s":
            self.v = max(-self.max_v, self.v - self.step)
        elif k == "a":
            self.w = min(self.max_w, self.w + self.step)
        elif k == "d":
            self.w = max(-self.max_w, self.w - self.step)
        elif k in (" ", "k"):
            self.v = self.w = 0.0
        elif k in ("q", "\x03", "\x1b"):
            return False
        return True

    def message(self) -> dict[str, dict[str, float]]:
        return {"linear": {"x": round(self.v, 6)}, "angular": {"z": round(self.w, 6)}}


@contextlib.contextmanager
def cbreak() -> Iterator[None]:
    """Keys one at a time, without echo, restored on the way out."""
    import termios
    import tty

    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)


def cmd_teleop(args: argparse.Namespace) -> int:
    drive = Drive(args.step, args.max_linear, args.max_angular)
    if args.keys is None and not sys.stdin.isatty():
        raise CliError("no terminal to read keys from; give --keys to play a script", USAGE)
    e = names.endpoint("/control/cmd_vel", ("sub",))
    assert e is BY_NAME["/control/cmd_vel"]
    period = 1.0 / max(1.0, args.rate)
    with connect(args) as robot:
        names.check_served("/control/cmd_vel", e, robot.info)
        try:
            if args.keys is not None:
                for k in args.keys:
                    if not drive.key(k):
                        break
                    robot.publish("/control/cmd_vel", drive.message())
                    time.sleep(period)
            else:
                _interactive(robot, drive, period)
        except KeyboardInterrupt:
            pass
        finally:
            drive.v = drive.w = 0.0
            robot.publish("/control/cmd_vel", drive.message())  # stop now, not at the watchdog
    return OK


def _interactive(robot: Robot, drive: Drive, period: float) -> None:
    print(HELP, flush=True)
    fd = sys.stdin.fileno()
    with cbreak():
        next_t = time.monotonic()
        while True:
            ready, _, _ = select.select([fd], [], [], max(0.0, next_t - time.monotonic()))
            if ready:
                k = os.read(fd, 1).decode(errors="ignore").lower()
                if not drive.key(k):
                    break
            if time.monotonic() >= next_t:
                robot.publish("/control/cmd_vel", drive.message())
                next_t += period
                sys.stdout.write(
                    f"\rlinear.x {drive.v:+.2f} m/s  angular.z {drive.w:+.2f} rad/s   "
                )
                sys.stdout.flush()
    print()
