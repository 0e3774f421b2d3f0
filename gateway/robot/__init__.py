"""The robot itself, apart from any backend: its links, joints, limits and frames
(:mod:`.description`), the parts around the 20 joints (:mod:`.parts`: base modules,
hands, grippers) and the MJCF written from them (:mod:`.mjcf`), which MuJoCo simulates
and the controller's Pinocchio model reads."""

from .description import BY_JOINT, HOME, LINKS, DescriptionError, Link, limits_from_description
from .mjcf import mjcf, robot_xml
from .parts import Tool

__all__ = [
    "BY_JOINT",
    "HOME",
    "LINKS",
    "DescriptionError",
    "Link",
    "Tool",
    "limits_from_description",
    "mjcf",
    "robot_xml",
]
