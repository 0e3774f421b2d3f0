"""robot-gateway's robot as a LeRobot robot: ``--robot.type=rgw`` (docs/lerobot.md)."""

from .config_rgw import RgwConfig
from .rgw import Rgw

__all__ = ["Rgw", "RgwConfig"]
