"""A client for the dead-man test and bench: connects (with ``stop_on_loss`` or not),
starts a long left-arm MoveJoint, drives the base forward at 20 Hz, prints ``moving``
and goes on until it is killed.

    python tests/deadman_client.py LOCATOR 1|0
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gateway.client import connect

#: the left arm's far target: about 0.8 rad from HOME on every joint (a few seconds at
#: the test's SpeedRatio), well inside the joint limits
LEFT_TARGET = [0.5, 1.0, -0.8, -0.5, 0.8, 0.2, 0.8]
VX = 0.3  # m/s: at 0.8 m/s^2 the base needs 0.375 s to stop


def main() -> None:
    locator, flag = sys.argv[1], sys.argv[2] == "1"
    robot = connect(locator, timeout=20, stop_on_loss=flag)
    robot.left_arm.move_joint(LEFT_TARGET, timeout=20)
    robot.base.drive(VX)
    print("moving", flush=True)
    while True:  # until SIGKILL: the base's watchdog never fires while this runs
        time.sleep(0.05)
        robot.base.drive(VX)


if __name__ == "__main__":
    main()
