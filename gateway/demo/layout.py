"""What one frame of a demonstration holds: the names of ``observation.state`` and
``action``, and the cameras.

Both vectors have the same entries in the same order, so an action is the state it
commands: the 20 joints (rad, feedback order), the end effectors (closure %, 0 open,
100 closed: one per gripper, or six per hand in the document's joint order), and the
base velocity (vx, vy m/s and wz rad/s in the base frame). The names go into
``meta/info.json`` (the features' ``names``), which is how a LeRobot policy or
``lerobot_robot_rgw`` maps a vector back onto the robot.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Final

from schemas.hands import HAND_JOINTS
from schemas.joints import JOINT_NAMES

#: The end effectors a layout can have (what ``rgw sim --end-effector`` fits).
END_EFFECTORS: Final = ("grippers", "hands")
#: The base velocity's entries, in the order of ``/control/cmd_vel``'s fields.
BASE_NAMES: Final = ("BASE_VX", "BASE_VY", "BASE_WZ")
#: A camera's name: what ``observation.images.<name>`` and the video folder carry.
_CAMERA: Final = re.compile(r"[a-z][a-z0-9_]{0,31}")


class LayoutError(ValueError):
    """A layout's arguments break a rule (the message names it)."""


@dataclass(frozen=True)
class Camera:
    """A camera whose frames the dataset keeps: ``name`` (its topic's last part, e.g.
    ``left_eye``), and the size its frames are stored at (even, for yuv420p)."""

    name: str
    width: int
    height: int

    def __post_init__(self) -> None:
        if not _CAMERA.fullmatch(self.name):
            raise LayoutError(
                f"camera name must match {_CAMERA.pattern} (a folder name), got {self.name!r}"
            )
        for what, v in (("width", self.width), ("height", self.height)):
            if not (16 <= v <= 4096 and v % 2 == 0):
                raise LayoutError(f"camera {self.name}: {what} must be even, 16-4096, got {v}")

    @property
    def key(self) -> str:
        return f"observation.images.{self.name}"


@dataclass(frozen=True)
class Layout:
    """The entries of a frame: which end effectors, and which cameras."""

    end_effector: str = "grippers"
    cameras: tuple[Camera, ...] = ()
    names: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        if self.end_effector not in END_EFFECTORS:
            raise LayoutError(
                f"end_effector must be one of {', '.join(END_EFFECTORS)}, got {self.end_effector!r}"
            )
        seen = [c.name for c in self.cameras]
        if len(set(seen)) != len(seen):
            raise LayoutError(f"cameras must be named once each, got {', '.join(seen)}")
        object.__setattr__(self, "names", (*JOINT_NAMES, *self.tool_names, *BASE_NAMES))

    @property
    def tool_names(self) -> tuple[str, ...]:
        """The end effectors' entries: ``LEFT_GRIPPER``, or ``LEFT_HAND THUMB MCP``..."""
        if self.end_effector == "grippers":
            return ("LEFT_GRIPPER", "RIGHT_GRIPPER")
        return tuple(f"{side}_HAND {j}" for side in ("LEFT", "RIGHT") for j in HAND_JOINTS)

    @property
    def size(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)
