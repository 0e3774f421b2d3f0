"""The frame loop shared by the scripted demonstrator and ``rgw act run``: on each tick
of the robot's clock, observe, ask for the action, send it, and (when recording) keep
the frame.

The loop stops when the actions run out, at ``max_frames``, when ``stop`` is set
(Ctrl-C, a key, the SDK), and on the robot's side: a protective stop or a motor
drop-out (the status leaves Running / Idle), or the joint stream ended by the robot
(StopMove, another motion, the stream's watchdog). It never reopens a stream the robot
ended. A policy runs only in the ACT system mode (:func:`require_act_mode`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from gateway.client import Robot

from .actuator import Actuator
from .episode import Episode
from .observer import Observer, stamp_of
from .policy import Ensembler, Observation, Policy

#: the ACT system mode (schemas.supervisor.SYSTEM_MODES)
ACT: Final = 4
STATUS: Final = "/supervisor/system_status"

NextAction = Callable[[int, Observation], Any]


class NotActMode(RuntimeError):
    """A policy was asked to run outside the ACT system mode."""


@dataclass(frozen=True)
class Outcome:
    """How a run ended: ``frames`` sent, ``why`` it stopped, whether that was its end
    (``finished``: the actions ran out or max_frames) rather than a stop."""

    frames: int
    why: str
    finished: bool


def require_act_mode(robot: Robot, timeout: float = 10.0) -> None:
    """NotActMode unless the supervisor says the robot is in ACT mode."""
    st = robot.next(STATUS, timeout=timeout)
    mode = st.current_mode
    if mode.mode != ACT:
        raise NotActMode(
            f"a policy runs in the ACT system mode (4) only; the robot is in "
            f"{mode.mode_name or mode.mode} ({mode.mode}): switch with "
            "rgw action /supervisor/change_system_mode '{target_mode: ACT}'"
        )


def drive(
    observer: Observer,
    actuator: Actuator,
    next_action: NextAction,
    fps: int,
    *,
    task: str = "",
    episode: Episode | None = None,
    max_frames: int | None = None,
    stop: threading.Event | None = None,
    timeout: float = 10.0,
) -> Outcome:
    """Run the loop (see the module's docstring); ``actuator`` is open."""
    stop = stop or threading.Event()
    layout = observer.layout()
    t0 = observer.now(timeout)
    k = 0
    while True:
        if max_frames is not None and k >= max_frames:
            return Outcome(k, f"{max_frames} frames", True)
        if stop.is_set():
            return Outcome(k, "stopped", False)
        why = actuator.ended()
        if why:
            return Outcome(k, why, False)
        js = observer.tick(t0 + k / fps, timeout)
        state = observer.state(js)
        images = observer.images() if layout.cameras else {}
        obs: Observation = {
            "observation.state": state,
            **{f"observation.images.{n}": img for n, img in images.items()},
            "task": task,
            "frame_index": k,
            "timestamp": k / fps,
        }
        action = next_action(k, obs)
        if action is None:
            return Outcome(k, "the actions ran out", True)
        a: npt.NDArray[np.float64] = np.asarray(action, dtype=float)
        actuator.send(a)
        if episode is not None:
            episode.add(state, a, stamp_of(js), images)
        k += 1


def ensembled(policy: Policy, size: int) -> NextAction:
    """``policy`` as the loop's ``next_action``, with temporal ensembling."""
    ens = Ensembler(size)

    def next_action(_k: int, obs: Observation) -> Any:
        chunk = policy(obs)
        return None if chunk is None else ens.step(chunk)

    return next_action
