"""``rgw ros2-interfaces``: build the robot's ROS 2 interface packages (code in
``gateway/ros2/build.py``)."""

from __future__ import annotations

from gateway.ros2 import build

from .common import Subparsers, command


def register(sub: Subparsers) -> None:
    p = command(
        sub, "ros2-interfaces", "build the robot's ROS 2 interface packages", build.EXAMPLES
    )
    build.add_arguments(p)
    p.set_defaults(func=build.run)
