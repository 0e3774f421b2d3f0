"""Section 3 of the document: dexterous hands and two-finger grippers (all in percent)."""

from __future__ import annotations

from typing import Final

import msgspec

from ._base import (
    CommandError,
    Lenient,
    Strict,
    UInt8,
    check_enum,
    check_names,
    check_one_per_name,
    check_range,
    message,
    quote,
)
from .std import Header

#: Canonical hand joint names, feedback order (ruling 2: spelled with a space).
HAND_JOINTS: Final = ("THUMB MCP", "THUMB CMC", "INDEX MCP", "MIDDLE MCP", "RING MCP", "LITTLE MCP")
_HAND_LOOKUP: Final = {n.replace(" ", "").upper(): n for n in HAND_JOINTS}

HAND_MODES: Final = {0: "position", 1: "velocity", 2: "current"}
#: Motor states of hand joints and grippers.
MOTOR_STATES: Final = {0: "IDLE", 1: "RUNNING", 2: "STALL", 3: "UNKNOWN"}
IDLE, RUNNING, STALL, UNKNOWN = 0, 1, 2, 3
GRIPPER_JOINTS: Final = ("FINGER",)


def canonical_hand_joint(name: str) -> str | None:
    """``"thumbmcp"``, ``"THUMB MCP"`` and ``"Thumb Mcp"`` all name ``"THUMB MCP"``."""
    return _HAND_LOOKUP.get(name.replace(" ", "").upper())


@message("robot_interfaces/msg/HandState")
class HandState(Lenient):
    """``/feedback/hand/*``: per joint (order of ``name``, ruling 1) position [0, 100] %,
    velocity %/s, current %, state 0 IDLE, 1 RUNNING, 2 STALL, 3 UNKNOWN."""

    header: Header = msgspec.field(default_factory=Header)
    name: list[str] = msgspec.field(default_factory=lambda: list(HAND_JOINTS))
    position: list[float] = msgspec.field(default_factory=list)
    velocity: list[float] = msgspec.field(default_factory=list)
    current: list[float] = msgspec.field(default_factory=list)
    state: list[int] = msgspec.field(default_factory=list)


@message("robot_interfaces/msg/HandCommand")
class HandCommand(Strict):
    """``/control/hand/*``: any subset of the six joints in any order (names with or
    without the space, any case); an empty ``name`` means the six joints in feedback
    order (the document's default); ``mode`` 0 position ``value`` in [0, 100] %,
    1 velocity in [-100, 100] %, 2 current in [-100, 100] %; one value per name."""

    header: Header = msgspec.field(default_factory=Header)
    name: list[str] = msgspec.field(default_factory=list)
    mode: UInt8 = 0
    value: list[float] = msgspec.field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.name:  # the document: name defaults to the six joints
            self.name = list(HAND_JOINTS)
        check_names("name", self.name, canonical_hand_joint, HAND_JOINTS, "hand joint")
        check_enum("mode", self.mode, tuple(HAND_MODES))
        check_one_per_name("value", self.value, self.name)
        lo = 0.0 if self.mode == 0 else -100.0
        check_range("value", self.value, lo, 100.0, "%")

    def canonical_names(self) -> list[str]:
        return [canonical_hand_joint(n) or n for n in self.name]


@message("robot_interfaces/msg/GripperState")
class GripperState(Lenient):
    """``/feedback/gripper/*``: ``name`` ["FINGER"], position [0, 100] % (0 open, 100
    closed), state 0 IDLE, 1 RUNNING, 2 STALL, 3 UNKNOWN."""

    header: Header = msgspec.field(default_factory=Header)
    name: list[str] = msgspec.field(default_factory=lambda: list(GRIPPER_JOINTS))
    position: list[float] = msgspec.field(default_factory=list)
    state: list[int] = msgspec.field(default_factory=list)


@message("robot_interfaces/msg/GripperCommand")
class GripperCommand(Strict):
    """``/control/gripper/*``: ``position`` one closure in [0, 100] % (0 open, 100 closed);
    ``name`` empty or ["FINGER"]; ``state`` is ignored, as the document defines."""

    header: Header = msgspec.field(default_factory=Header)
    name: list[str] = msgspec.field(default_factory=lambda: list(GRIPPER_JOINTS))
    position: list[float] = msgspec.field(default_factory=list)
    state: list[UInt8] = msgspec.field(default_factory=list)

    def __post_init__(self) -> None:
        for i, n in enumerate(self.name):
            if n.strip().upper() != "FINGER":
                raise CommandError(
                    "unknown_name",
                    f'a gripper has one joint "FINGER", got {quote(n)}',
                    f"name[{i}]",
                )
        if len(self.name) > 1:
            raise CommandError("bad_length", 'a gripper has one joint "FINGER"', "name")
        if len(self.position) != 1:
            raise CommandError(
                "bad_length", f"needs one closure value, got {len(self.position)}", "position"
            )
        check_range("position", self.position, 0.0, 100.0, "%")
