"""The robot's own ROS 2 system behind the gateway: ``rgw serve --backend ros2``.

Needs the ``ros2`` extra (rclpy) and the robot's interface packages
(``rgw ros2-interfaces install``). :func:`make` is the one way to build it, from the
command line's options.
"""

from __future__ import annotations

from typing import Any

from gateway.provider import Backend


def make(**options: Any) -> Backend:
    """The ROS 2 backend from ``rgw serve``'s options: ``domain_id`` (None: the
    ``ROS_DOMAIN_ID`` of the environment), ``namespace`` (the robot's ROS namespace),
    ``ros_names`` (``plain``, or ``sim`` for a vendor simulator's twins)."""
    from .backend import Ros2Backend  # rclpy loads only when asked for

    return Ros2Backend(**options)


__all__ = ["make"]
