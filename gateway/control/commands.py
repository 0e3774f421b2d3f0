"""The controller's inbox: what other threads ask of the loop, as typed commands.

Client threads (Zenoh callbacks, action goals) check a request and post one of these;
the loop applies them at the start of its next cycle, in order
(``Controller._apply``, a ``match`` over these types). Each is small and immutable,
so posting one is a deque append and no lock is held while the loop computes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .modes import RunMode
from .motions import Motion, Stream


@dataclass(frozen=True, slots=True)
class TrackJoints:
    """/control/joint_position: track ``target`` (rad) for the joints ``idx``."""

    idx: np.ndarray
    target: np.ndarray


@dataclass(frozen=True, slots=True)
class StreamFrame:
    """One frame of ``stream``: joint targets (rad), tool poses by side (for an
    end-effector stream), or None (a last frame without values)."""

    stream: Stream
    data: np.ndarray | dict[str, Any] | None
    finished: bool


@dataclass(frozen=True, slots=True)
class CloseStream:
    """End ``stream`` (if still open) for ``why``."""

    stream: Stream
    why: str


@dataclass(frozen=True, slots=True)
class StopMove:
    """StopMove: drop the queue, stop the active motion within the limits; ``stop``
    finishes when the robot is at rest."""

    stop: Motion


@dataclass(frozen=True, slots=True)
class Hold:
    """The whole robot holds (a stop-on-loss client vanished): drop the queue, stop the
    active motion or stream and any joint_position target within the limits, for
    ``why``; unlike StopMove it has no goal of its own."""

    why: str


@dataclass(frozen=True, slots=True)
class Cancel:
    """A canceled goal's ``motion``, if it is the active one: stop it within the limits."""

    motion: Motion


@dataclass(frozen=True, slots=True)
class UpdateLimits:
    """SpeedRatio or SafeLevel changed: rescale the limits."""


@dataclass(frozen=True, slots=True)
class SetTcp:
    """The tool frame of ``side`` relative to its flange: [x, y, z, qw, qx, qy, qz]."""

    side: str
    pose: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class ClearError:
    """Leave Error for Idle (holding where the fault left the robot)."""


@dataclass(frozen=True, slots=True)
class SwitchMode:
    mode: RunMode


@dataclass(frozen=True, slots=True)
class SetJointGains:
    """Joint impedance gains of the 14 arm joints (Nm/rad, Nm s/rad); None keeps one."""

    stiffness: np.ndarray | None = None
    damping: np.ndarray | None = None


@dataclass(frozen=True, slots=True)
class SetCartesianGains:
    """Cartesian impedance stiffness (N/m) and damping ratio; None keeps one."""

    stiffness: float | None = None
    damping_ratio: float | None = None


@dataclass(frozen=True, slots=True)
class MotorDropout:
    """Motor ``joint`` (index) drops out of EtherCAT OP for ``seconds`` (sim only)."""

    joint: int
    seconds: float


Command = (
    TrackJoints
    | StreamFrame
    | CloseStream
    | StopMove
    | Hold
    | Cancel
    | UpdateLimits
    | SetTcp
    | ClearError
    | SwitchMode
    | SetJointGains
    | SetCartesianGains
    | MotorDropout
)
