"""The robot description moved to :mod:`gateway.robot`; these names stay for old imports."""

from gateway.robot.description import (
    BY_JOINT,
    HOME,
    LINKS,
    DescriptionError,
    Link,
    limits_from_description,
)
from gateway.robot.mjcf import mjcf, robot_xml

__all__ = [
    "BY_JOINT",
    "HOME",
    "LINKS",
    "DescriptionError",
    "Link",
    "limits_from_description",
    "mjcf",
    "robot_xml",
]
