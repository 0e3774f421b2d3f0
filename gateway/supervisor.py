"""The supervisor of system modes (section 6 of the document).

It publishes ``/supervisor/system_status`` (current and start-up mode) once a second and
on every change, and executes ``/supervisor/change_system_mode`` goals: it stops the
nodes of the current mode that the target does not run, starts those of the target
(reporting each real stop and start as progress 0-100 and its status text) and, when
``startup`` is set, stores the target as the start-up mode in its state file, written
atomically so a crash never leaves half a file. Two goals never switch at once: a new
goal waits for the running one. A canceled switch goes back to the mode it started from.
At start the nodes of the start-up mode are started.

Modes and their nodes (ruling 11; the robot's own controller, its base commands and its
sensors work in every mode):

* 1 AUTONOMOUS: localization_node, navigation, docking
* 2 TELEOPERATION: localization_node
* 3 MAPPING: mapping_node
* 4 ACT: localization_node
* 99 STANDBY: none (where the robot starts when no start-up mode is stored)

The nodes run in a :class:`NodeHost` (the simulator's navigation stack; a hardware
backend forwards to the robot's own); nodes no host runs are reported as not available.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import threading
from pathlib import Path
from typing import Any, Final, Protocol, runtime_checkable

import msgspec

from schemas import (
    SYSTEM_MODES,
    ChangeSystemMode_Feedback,
    ChangeSystemMode_Result,
    SystemMode,
    SystemStatus,
)

from . import children
from .provider import GoalHandle, Hub, Provider

log = logging.getLogger("robot_gateway.supervisor")

STANDBY: Final = 99
MODE_NODES: Final[dict[int, tuple[str, ...]]] = {
    0: (),
    1: ("localization_node", "navigation", "docking"),
    2: ("localization_node",),
    3: ("mapping_node",),
    4: ("localization_node",),
    99: (),
}


def modes_running(node: str) -> str:
    """The modes that run ``node``, in words (for ``unavailable`` replies)."""
    names = [SYSTEM_MODES[m] for m, nodes in MODE_NODES.items() if node in nodes]
    return " or ".join(names) if names else "no mode"


@runtime_checkable
class NodeHost(Protocol):
    """Runs some of the modes' nodes. ``start_node`` / ``stop_node`` return what they
    did, in words; ``busy`` says why a node cannot stop now (None when it can)."""

    def hosts(self, node: str) -> bool: ...

    def start_node(self, node: str, mode: str) -> str: ...

    def stop_node(self, node: str, mode: str) -> str: ...

    def busy(self, node: str) -> str | None: ...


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
        self,
        state_file: Path | None = None,
        step_s: float = 0.2,
        period_s: float = 1.0,
        nodes: NodeHost | None = None,
        initial_startup: int | None = None,
    ) -> None:
        if step_s < 0 or period_s <= 0:
            raise ValueError("step_s must be >= 0 and period_s > 0")
        if initial_startup is not None and initial_startup not in SYSTEM_MODES:
            raise ValueError(f"initial_startup must be a system mode, got {initial_startup}")
        self.state_file = state_file
        self.step_s = step_s
        self.period_s = period_s
        self.nodes = nodes
        self.startup = self._load_startup()
        fresh = self.state_file is not None and not self.state_file.exists()
        if initial_startup is not None and fresh:  # a new state directory: the backend asks
            self.startup = initial_startup
            self._save()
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

    def _hosted(self, mode: int) -> list[str]:
        return [n for n in MODE_NODES.get(mode, ()) if self.nodes and self.nodes.hosts(n)]

    def _loop(self) -> None:
        with self._switch:  # the start-up mode's nodes, before any switch
            for n in self._hosted(self.current):
                try:
                    assert self.nodes is not None
                    log.info("start-up: %s", self.nodes.start_node(n, SYSTEM_MODES[self.current]))
                except Exception as e:
                    if self._stop.is_set() or children.stopping.is_set():
                        log.info("start-up: %s not started: the gateway is stopping (%s)", n, e)
                        break
                    log.exception("starting %s at start-up failed", n)
        while not self._stop.is_set():
            self.hub.publish(STATUS, self.status())
            self._stop.wait(self.period_s)

    def execute(self, name: str, goal: GoalHandle) -> msgspec.Struct:
        target: int = goal.goal.target_mode.mode
        with self._switch:
            origin = self.current
            stops = [n for n in self._hosted(origin) if n not in self._hosted(target)]
            starts = [n for n in self._hosted(target) if n not in self._hosted(origin)]
            for n in stops:
                reason = self.nodes.busy(n) if self.nodes else None
                if reason:
                    return goal.abort(
                        ChangeSystemMode_Result(
                            success=False,
                            message=f"cannot leave {SYSTEM_MODES[origin]} now: {reason}",
                        )
                    )
            steps = [("stop", n) for n in stops] + [("start", n) for n in starts]
            total = len(steps) + 1
            done: list[tuple[str, str]] = []
            for i, (what, n) in enumerate(steps):
                goal.publish_feedback(
                    ChangeSystemMode_Feedback(
                        progress=100.0 * i / total,
                        status=f"{what}ping {n}" if what == "stop" else f"starting {n}",
                    )
                )
                if goal.wait_cancel(self.step_s):
                    self._undo(done, SYSTEM_MODES[origin])
                    return goal.canceled(
                        ChangeSystemMode_Result(
                            success=False, message=f"canceled; still in {SYSTEM_MODES[origin]}"
                        )
                    )
                assert self.nodes is not None
                try:
                    text = (
                        self.nodes.stop_node(n, SYSTEM_MODES[target])
                        if what == "stop"
                        else self.nodes.start_node(n, SYSTEM_MODES[target])
                    )
                except Exception as e:
                    self._undo(done, SYSTEM_MODES[origin])
                    return goal.abort(
                        ChangeSystemMode_Result(
                            success=False,
                            message=f"{what} {n} failed ({e}); still in {SYSTEM_MODES[origin]}",
                        )
                    )
                done.append((what, n))
                goal.publish_feedback(
                    ChangeSystemMode_Feedback(progress=100.0 * (i + 0.5) / total, status=text)
                )
            if not steps and origin != target:  # nothing to stop or start, still a switch
                goal.publish_feedback(
                    ChangeSystemMode_Feedback(
                        progress=50.0, status=f"switching to {SYSTEM_MODES[target]}"
                    )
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
            missing = [
                n for n in MODE_NODES.get(target, ()) if not (self.nodes and self.nodes.hosts(n))
            ]
            note = f" ({', '.join(missing)} not available on this robot)" if missing else ""
            goal.publish_feedback(
                ChangeSystemMode_Feedback(progress=100.0, status=f"in {SYSTEM_MODES[target]}{note}")
            )
        self.hub.publish(STATUS, self.status())
        extra = " (also the start-up mode)" if goal.goal.startup else ""
        ran = "; ".join(f"{w}ped {n}" if w == "stop" else f"started {n}" for w, n in done)
        return ChangeSystemMode_Result(
            success=True,
            message=f"switched to {SYSTEM_MODES[target]}{extra}" + (f": {ran}" if ran else ""),
        )

    def _undo(self, done: list[tuple[str, str]], mode: str) -> None:
        """Put back what a canceled or failed switch already did, last first."""
        assert self.nodes is not None or not done
        for what, n in reversed(done):
            try:
                if self.nodes is not None:
                    if what == "stop":
                        self.nodes.start_node(n, mode)
                    else:
                        self.nodes.stop_node(n, mode)
            except Exception:
                log.exception("undoing %s %s failed", what, n)

    def _save(self) -> None:
        if self.state_file is not None:
            payload: dict[str, Any] = {"startup_mode": self.startup}
            atomic_write(self.state_file, json.dumps(payload).encode())
