"""Recoveries: what the navigator does when its path is blocked and no new plan helps.

Nav2's recovery behaviours, in the order its default behaviour tree tries them between
replans: **stop** and wait (``wait_s``: a person or a moved object may go away, and the
obstacle layer clears what left), then **back up** ``backup_dist`` at ``backup_speed``
(only when the outline behind is clear on the costmap), then replan; after
``max_rounds`` rounds without a clear path the goal fails. Each behaviour is a small
state machine stepped at the control rate: ``step(pose, dt) -> ((vx, wz), done)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .costmap import Costmap
from .se2 import Pose2


@dataclass(frozen=True)
class RecoveryParams:
    wait_s: float = 1.0
    backup_dist: float = 0.15
    backup_speed: float = 0.08
    max_rounds: int = 2
    decel: float = 0.6

    def __post_init__(self) -> None:
        if not self.wait_s >= 0 or not self.backup_dist >= 0 or not self.backup_speed > 0:
            raise ValueError("wait_s and backup_dist must be >= 0, backup_speed > 0")
        if self.max_rounds < 1:
            raise ValueError(f"max_rounds must be >= 1, got {self.max_rounds}")


def _toward(v0: float, v: float, step: float) -> float:
    return v0 + max(-step, min(step, v - v0))


class Wait:
    """Brake to rest, then stand still for ``seconds``."""

    name = "stop and wait"

    def __init__(self, seconds: float, decel: float, cmd: tuple[float, float]) -> None:
        self.left = seconds
        self.decel = decel
        self.cmd = cmd

    def step(self, pose: Pose2, dt: float, cm: Costmap) -> tuple[tuple[float, float], bool]:
        v = _toward(self.cmd[0], 0.0, self.decel * dt)
        w = _toward(self.cmd[1], 0.0, 2 * self.decel * dt)
        self.cmd = (v, w)
        if abs(v) < 1e-3 and abs(w) < 1e-3:
            self.left -= dt
        return self.cmd, self.left <= 0


class BackUp:
    """Drive straight back ``distance`` at ``speed``, if the outline behind is clear."""

    name = "back up"

    def __init__(self, distance: float, speed: float, decel: float) -> None:
        self.distance, self.speed, self.decel = distance, speed, decel
        self.start: Pose2 | None = None
        self.cmd = (0.0, 0.0)

    def step(self, pose: Pose2, dt: float, cm: Costmap) -> tuple[tuple[float, float], bool]:
        if self.start is None:
            self.start = pose
        moved = math.hypot(pose[0] - self.start[0], pose[1] - self.start[1])
        behind = np.array(
            [
                [
                    pose[0] - s * math.cos(pose[2]),
                    pose[1] - s * math.sin(pose[2]),
                    pose[2],
                ]
                for s in np.linspace(0.02, 0.1, 5)
            ]
        )
        go = moved < self.distance and bool(cm.footprint_clear(behind, padding=0.0).all())
        v = _toward(self.cmd[0], -self.speed if go else 0.0, self.decel * dt)
        self.cmd = (v, 0.0)
        return self.cmd, not go and abs(v) < 1e-3


class Recoveries:
    """The rounds of stop, back up: ``next()`` gives the next behaviour (None: give
    up), ``reset()`` once a plan is clear again."""

    def __init__(self, params: RecoveryParams | None = None) -> None:
        self.params = params or RecoveryParams()
        self.rounds = 0
        self._queue: list[str] = []

    def reset(self) -> None:
        self.rounds = 0
        self._queue = []

    def next(self, cmd: tuple[float, float]) -> Wait | BackUp | None:
        pr = self.params
        if not self._queue:
            if self.rounds >= pr.max_rounds:
                return None
            self.rounds += 1
            self._queue = ["wait", "backup"]
        kind = self._queue.pop(0)
        if kind == "wait":
            return Wait(pr.wait_s, pr.decel, cmd)
        return BackUp(pr.backup_dist, pr.backup_speed, pr.decel)
