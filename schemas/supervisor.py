"""Section 6 of the document: the supervisor's system modes."""

from __future__ import annotations

from typing import Final

import msgspec

from ._base import CommandError, Lenient, Strict, UInt8, action, check_enum, message, quote

SYSTEM_MODES: Final = {
    0: "UNDEFINED",
    1: "AUTONOMOUS",
    2: "TELEOPERATION",
    3: "MAPPING",
    4: "ACT",
    99: "STANDBY",
}
#: Modes a ChangeSystemMode goal may target.
TARGET_MODES: Final = (1, 2, 3, 4)


@message("supervisor_interfaces/msg/SystemMode")
class SystemMode(Strict):
    """``mode`` 0 UNDEFINED, 1 AUTONOMOUS, 2 TELEOPERATION, 3 MAPPING, 4 ACT, 99 STANDBY
    (all services stopped) and its ``mode_name``."""

    mode: UInt8 = 0
    mode_name: str = ""

    @classmethod
    def of(cls, mode: int) -> SystemMode:
        return cls(mode=mode, mode_name=SYSTEM_MODES[mode])


@message("supervisor_interfaces/msg/SystemStatus")
class SystemStatus(Lenient):
    current_mode: SystemMode = msgspec.field(default_factory=SystemMode)
    startup_mode: SystemMode = msgspec.field(default_factory=SystemMode)


class ChangeSystemMode_Goal(Strict):
    """Switch to ``target_mode`` (1-4; ``mode_name`` may be empty or must match);
    ``startup`` also makes it the mode the robot starts in."""

    target_mode: SystemMode
    startup: bool = False

    def __post_init__(self) -> None:
        m = self.target_mode
        check_enum("target_mode.mode", m.mode, TARGET_MODES)
        if m.mode_name not in ("", SYSTEM_MODES[m.mode]):
            raise CommandError(
                "bad_value",
                f"mode {m.mode} is named {SYSTEM_MODES[m.mode]!r}, got {quote(m.mode_name)}",
                "target_mode.mode_name",
            )


class ChangeSystemMode_Result(Lenient):
    success: bool = False
    message: str = ""


class ChangeSystemMode_Feedback(Lenient):
    """``progress`` in [0, 100] and a ``status`` text."""

    progress: float = 0.0
    status: str = ""


ChangeSystemMode = action(
    "supervisor_interfaces/action/ChangeSystemMode",
    ChangeSystemMode_Goal,
    ChangeSystemMode_Result,
    ChangeSystemMode_Feedback,
)
