"""Straight lines and turns in place, closed on odometry: ``/control/ctrl_pose``'s motion
(ruling 17) and the docking's.

A relative goal ``g = (dx, dy, dyaw)`` from the odometry pose ``s`` becomes at most three
:class:`Step` s in the odometry frame (:func:`steps_to`): turn to face the target point
(or to put the back to it when it lies behind: the base then drives backwards), drive
the straight line from ``s`` to ``s * g``, turn to ``s.yaw + dyaw``. No planning.

Each odometry sample (50 Hz), :func:`command` gives the twist for the current step:

* a turn, with ``e = wrap(target - yaw)``: ``wz = sign(e) clip(min(sqrt(2 a_w |e|),
  k_w |e|), creep_w, max_w)``: the braking curve of a deceleration ``a_w`` far away,
  proportional near the end, never slower than a creep so it arrives; done at
  ``|e| <= turn_tolerance``;
* a line from ``p0`` to ``p1``, ``u = (p1 - p0) / |p1 - p0|``: ``along = (p1 - p) . u``
  (what is left), ``cross = u x (p - p0)`` (left of the line: positive); the speed
  follows the same braking curve on ``along`` (its sign backs up an overshoot), and the
  heading is steered to ``eh* = atan(k_c cross)`` from the line's, which brings the
  cross-track error back (``d cross / dt = -v sin(eh)``, forwards and backwards alike);
  done at ``|along| <= tolerance``.

The base's own rate limits (0.8 m/s^2, 1.5 rad/s^2) are above the profile's, so it
tracks it; the slow final approach (the creep speeds) makes the last millimetres
exact: the tolerances, 4 mm and 0.3 degree, are well inside the 2 cm / 1 degree goal.

:func:`in_the_way` is the guard: the nearest scan point, measured from the base's
footprint, in the direction of motion (ahead of the front face or behind the rear one,
in a corridor the base's width plus a side margin; for a turn, anything inside the
circle the corners sweep plus the clearance). A step stops when it is within
``clearance`` plus the current braking distance, so the base comes to rest no closer
than ``clearance`` (0.25 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from gateway.robot.description import BASE_HALF

from .se2 import Pose2, compose, wrap

#: the base's footprint, half length and half width (m; the robot's description), and
#: its corners' radius
HALF_LENGTH, HALF_WIDTH = BASE_HALF
CORNER_RADIUS: Final = math.hypot(HALF_LENGTH, HALF_WIDTH)
#: the base's own deceleration limit (backends/sim/chassis.py LINEAR_ACCEL)
BASE_DECEL: Final = 0.8
#: from a scan to a twist that acts on it: a scan period and an odometry sample
LATENCY_S: Final = 0.12


@dataclass(frozen=True)
class MotionParams:
    """The motion's limits and gains (m, rad, s)."""

    max_speed: float = 0.3
    max_turn: float = 0.6
    accel: float = 0.35  # the braking curve's deceleration, m/s^2
    turn_accel: float = 0.8  # rad/s^2
    gain: float = 4.0  # 1/s: the proportional part, the last few centimetres
    turn_gain: float = 4.0
    creep_speed: float = 0.02
    creep_turn: float = 0.05
    tolerance: float = 0.004
    turn_tolerance: float = math.radians(0.3)
    heading_gain: float = 1.5  # 1/s
    cross_gain: float = 8.0  # rad/m
    line_max_turn: float = 0.15  # rad/s while driving a line
    clearance: float = 0.25  # m kept to an obstacle in the direction of motion
    side_margin: float = 0.05  # m each side of the base's corridor

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_turn", "accel", "turn_accel", "tolerance"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0 < self.creep_speed < self.max_speed:
            raise ValueError("creep_speed must be in (0, max_speed)")
        if not 0 < self.creep_turn < self.max_turn:
            raise ValueError("creep_turn must be in (0, max_turn)")
        if self.clearance < 0:
            raise ValueError(f"clearance must be >= 0, got {self.clearance}")


@dataclass(frozen=True)
class Step:
    """A turn in place to ``yaw``, or a straight line from ``start`` to ``end`` (odometry
    frame), driven backwards when ``reverse``."""

    kind: str  # "turn" or "line"
    yaw: float = 0.0
    start: tuple[float, float] = (0.0, 0.0)
    end: tuple[float, float] = (0.0, 0.0)
    reverse: bool = False

    @property
    def length(self) -> float:
        return math.dist(self.start, self.end) if self.kind == "line" else 0.0


def turn(yaw: float) -> Step:
    return Step("turn", yaw=wrap(yaw))


def line(start: tuple[float, float], end: tuple[float, float], reverse: bool = False) -> Step:
    return Step("line", start=start, end=end, reverse=reverse)


def steps_to(
    start: Pose2, goal: Pose2, params: MotionParams | None = None, final_turn: bool = True
) -> list[Step]:
    """The turn, line and turn that take the base from ``start`` to ``start * goal``
    (``goal`` relative to ``start``); a part too small to matter is left out, and the
    final turn when not ``final_turn`` (the line's end is what matters)."""
    p = params or MotionParams()
    end = compose(start, goal)
    out: list[Step] = []
    heading = start[2]
    if math.hypot(goal[0], goal[1]) > p.tolerance:
        bearing = math.atan2(goal[1], goal[0])
        reverse = abs(bearing) > math.pi / 2 + 1e-9
        face = wrap(bearing - math.pi) if reverse else bearing
        if abs(face) > p.turn_tolerance:
            heading = wrap(start[2] + face)
            out.append(turn(heading))
        out.append(line((start[0], start[1]), (end[0], end[1]), reverse))
    if final_turn and (abs(wrap(end[2] - heading)) > p.turn_tolerance or not out):
        out.append(turn(end[2]))
    return out


def _profile(remaining: float, accel: float, gain: float, creep: float, top: float) -> float:
    return min(top, max(creep, min(math.sqrt(2.0 * accel * remaining), gain * remaining)))


def command(step: Step, pose: Pose2, p: MotionParams) -> tuple[float, float, float, bool]:
    """(vx, wz, remaining, done) for ``step`` at the odometry pose ``pose``: remaining is
    m along a line, rad of a turn."""
    x, y, yaw = pose
    if step.kind == "turn":
        e = wrap(step.yaw - yaw)
        if abs(e) <= p.turn_tolerance:
            return 0.0, 0.0, abs(e), True
        w = _profile(abs(e), p.turn_accel, p.turn_gain, p.creep_turn, p.max_turn)
        return 0.0, math.copysign(w, e), abs(e), False
    (x0, y0), (x1, y1) = step.start, step.end
    length = math.hypot(x1 - x0, y1 - y0)
    ux, uy = ((x1 - x0) / length, (y1 - y0) / length) if length > 1e-9 else (1.0, 0.0)
    along = (x1 - x) * ux + (y1 - y) * uy
    if abs(along) <= p.tolerance:
        return 0.0, 0.0, abs(along), True
    cross = ux * (y - y0) - uy * (x - x0)
    v = _profile(abs(along), p.accel, p.gain, p.creep_speed, p.max_speed)
    sign = -1.0 if step.reverse else 1.0
    vx = sign * math.copysign(v, along)
    desired = math.atan2(uy, ux) + (math.pi if step.reverse else 0.0)
    eh = wrap(desired - yaw)
    # steer back onto the line while going the line's way with room to do it
    target = math.atan(p.cross_gain * cross) if along > 0.03 else 0.0
    wz = max(-p.line_max_turn, min(p.line_max_turn, p.heading_gain * (eh - target)))
    return vx, wz, abs(along), False


def braking_distance(speed: float) -> float:
    """How far the base goes from ``speed`` (m/s) before it is at rest, latency included."""
    return speed * speed / (2.0 * BASE_DECEL) + abs(speed) * LATENCY_S


def in_the_way(points: NDArray[np.float64], vx: float, wz: float, p: MotionParams) -> float | None:
    """The distance (m) from the base's footprint to the nearest of ``points`` (N, 2, in
    ``base_footprint``) in the direction of the twist (vx, wz); None when nothing is."""
    if len(points) == 0 or (vx == 0.0 and wz == 0.0):
        return None
    px, py = points[:, 0], points[:, 1]
    if vx != 0.0:
        ahead = px * math.copysign(1.0, vx) - HALF_LENGTH
        sel = (ahead > -0.02) & (np.abs(py) <= HALF_WIDTH + p.side_margin)
        if not sel.any():
            return None
        return float(max(0.0, ahead[sel].min()))
    r = np.hypot(px, py)
    outside = (np.abs(px) > HALF_LENGTH) | (np.abs(py) > HALF_WIDTH)
    sel = outside & (r < CORNER_RADIUS + p.clearance)
    if not sel.any():
        return None
    # from the footprint's rectangle
    dx = np.maximum(np.abs(px[sel]) - HALF_LENGTH, 0.0)
    dy = np.maximum(np.abs(py[sel]) - HALF_WIDTH, 0.0)
    return float(np.hypot(dx, dy).min())


def blocked(points: NDArray[np.float64], vx: float, wz: float, p: MotionParams) -> float | None:
    """The obstacle's distance when the base must stop now to keep ``p.clearance`` in its
    direction of motion (for a turn: one inside the swept circle plus the clearance)."""
    d = in_the_way(points, vx, wz, p)
    if d is None:
        return None
    if vx != 0.0:
        return d if d < p.clearance + braking_distance(vx) else None
    return d
