"""The supervisor of system modes (section 6 of the document).

It publishes ``/supervisor/system_status`` (current and start-up mode) once a second and
on every change, and executes ``/supervisor/change_system_mode`` goals: it stops the
services of the current mode, starts those of the target (reporting progress 0-100 as
it goes) and, when ``startup`` is set, stores the target as the start-up mode in its
state file, written atomically so a crash never leaves half a file. Two goals never
switch at once: a new goal waits for the running one. A canceled switch ends in the
mode it started from.

Modes and their services (STANDBY, 99, has none and is where the robot starts when no
start-up mode is stored):

* 1 AUTONOMOUS: localization, navigation
* 2 TELEOPERATION: motion streaming
* 3 MAPPING: mapping
* 4 ACT: motion, hands
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import threading
from pathlib import Path
from typing import Any, Final

import msgspec

from schemas import (
    SYSTEM_MODES,
    ChangeSystemMode_Feedback,
    ChangeSystemMode_Result,
    SystemMode,
    SystemStatus,
)

from .provider import GoalHandle, Hub, Provider

log = logging.getLogger("robot_gateway.supervisor")

STANDBY: Final = 99
MODE_SERVICES: Final[dict[int, tuple[str, ...]]] = {
    0: (),
    1: ("localization", "navigation"),
    2: ("motion streaming",),
    3: ("mapping",),
    4: ("motion", "hands"),
    99: (),
}
STATUS: Final = "/supervisor/system_status"
CHANGE: Final = "/supervisor/change_system_mode"


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a
    rename, so readers see the old file or the new one, never a part."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


class Supervisor(Provider):
    """Serves the two supervisor endpoints; ``step_s`` is the time each service takes
    to stop or start (simulated system services)."""

    provides = frozenset({STATUS, CHANGE})

    def __init__(
        self, state_file: Path | None = None, step_s: float = 0.2, period_s: float = 1.0
    ) -> None:
        if step_s < 0 or period_s <= 0:
            raise ValueError("step_s must be >= 0 and period_s > 0")
        self.state_file = state_file
        self.step_s = step_s
        self.period_s = period_s
        self.startup = self._load_startup()
        self.current = self.startup
        self._switch = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _load_startup(self) -> int:
        if self.state_file is None or not self.state_file.exists():
            return STANDBY
        try:
            mode = int(json.loads(self.state_file.read_text())["startup_mode"])
        except (ValueError, KeyError, TypeError, json.JSONDecodeError):
            log.warning("ignoring unreadable supervisor state %s", self.state_file)
            return STANDBY
        return mode if mode in SYSTEM_MODES else STANDBY

    def status(self) -> SystemStatus:
        return SystemStatus(
            current_mode=SystemMode.of(self.current), startup_mode=SystemMode.of(self.startup)
        )

    def start(self, hub: Hub) -> None:
        super().start(hub)
        self._thread = threading.Thread(target=self._loop, name="supervisor", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)

    def _loop(self) -> None:
        while not self._stop.is_set():
            self.hub.publish(STATUS, self.status())
            self._stop.wait(self.period_s)

    def execute(self, name: str, goal: GoalHandle) -> msgspec.Struct:
        target: int = goal.goal.target_mode.mode
        with self._switch:
            origin = self.current
            steps = (
                (
                    [f"stopping {s}" for s in MODE_SERVICES[origin]]
                    + [f"starting {s}" for s in MODE_SERVICES[target]]
                )
                if origin != target
                else []
            )
            total = len(steps) + 1
            for i, text in enumerate(steps):
                goal.publish_feedback(
                    ChangeSystemMode_Feedback(progress=100.0 * i / total, status=text)
                )
                if goal.wait_cancel(self.step_s):
                    return goal.canceled(
                        ChangeSystemMode_Result(
                            success=False, message=f"canceled; still in {SYSTEM_MODES[origin]}"
                        )
                    )
            self.current = target
            if goal.goal.startup:
                self.startup = target
                self._save()
            goal.publish_feedback(
                ChangeSystemMode_Feedback(progress=100.0, status=f"in {SYSTEM_MODES[target]}")
            )
        self.hub.publish(STATUS, self.status())
        extra = " (also the start-up mode)" if goal.goal.startup else ""
        return ChangeSystemMode_Result(
            success=True, message=f"switched to {SYSTEM_MODES[target]}{extra}"
        )

    def _save(self) -> None:
        if self.state_file is not None:
            payload: dict[str, Any] = {"startup_mode": self.startup}
            atomic_write(self.state_file, json.dumps(payload).encode())
