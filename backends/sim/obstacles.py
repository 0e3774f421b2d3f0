"""The movable obstacles (``world.OBSTACLES``) in the running simulation.

Each is a mocap body: setting its pose moves it at once, between two physics steps, and
the lidars (which see geom group 0) and the cameras see it from the next frame on. A
placement is checked before anything moves: a known name, a footprint inside the room
(``world.ROOM_INSIDE``) and clear of the robot's base, with a margin (a box dropped onto
the robot would push it through the floor). The obstacle's footprint is its rectangle
(a cylinder's: the square around it); two rectangles overlap unless an axis of one of
them separates them (the separating axis theorem).
"""

from __future__ import annotations

import math
import threading
from typing import Final

import mujoco
import numpy as np

from gateway.robot.description import BASE_HALF
from schemas import CommandError
from schemas._base import quote

from . import world

#: the clearance a placement keeps from the base's footprint (its box, BASE_HALF)
ROBOT_CLEARANCE: Final = 0.05
APPLY_TIMEOUT_S: Final = 2.0


def corners(x: float, y: float, yaw: float, hx: float, hy: float) -> np.ndarray:
    """The four corners (4, 2) of a rectangle of half sizes (hx, hy) at (x, y, yaw)."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons (K, 2) overlap: no edge normal of either separates
    their projections."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for ex, ey in edges:
            n = np.array([-ey, ex])
            pa, pb = a @ n, b @ n
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


class Obstacles:
    """Places, moves and parks the obstacles; :meth:`apply` runs in the loop."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.d = data
        self.mocap = {n: int(model.body(f"obstacle_{n}").mocapid[0]) for n in world.OBSTACLES}
        self._pending: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._lock = threading.Lock()
        self._applied = threading.Condition(self._lock)

    def footprint(self, name: str, x: float, y: float, yaw: float) -> np.ndarray:
        _, (hx, hy, _) = world.OBSTACLES[name]
        return corners(x, y, yaw, hx, hy)

    def check_name(self, name: str) -> None:
        if name not in world.OBSTACLES:
            raise CommandError(
                "unknown_name",
                f"unknown obstacle {quote(name)}; obstacles are {', '.join(world.OBSTACLES)}",
                "name",
            )

    def check(
        self, name: str, x: float, y: float, yaw: float, robot: tuple[float, float, float]
    ) -> None:
        """Raise CommandError (field and rule) unless ``name`` may stand at (x, y, yaw)
        with the robot's base at ``robot`` (x, y, yaw in the world)."""
        self.check_name(name)
        fp = self.footprint(name, x, y, yaw)
        x0, y0, x1, y1 = world.ROOM_INSIDE
        for field, lo, hi, k in (("x", x0, x1, 0), ("y", y0, y1, 1)):
            if fp[:, k].min() < lo or fp[:, k].max() > hi:
                raise CommandError(
                    "out_of_range",
                    f"{name} at {field} = {(x, y)[k]:g} m reaches outside the room "
                    f"({field} in [{lo:g}, {hi:g}] m inside the walls)",
                    field,
                )
        hx, hy = BASE_HALF
        base = corners(*robot, hx + ROBOT_CLEARANCE, hy + ROBOT_CLEARANCE)
        if overlap(fp, base):
            raise CommandError(
                "not_allowed",
                f"{name} at ({x:g}, {y:g}) would overlap the robot's base at "
                f"({robot[0]:.2f}, {robot[1]:.2f}) (keep {ROBOT_CLEARANCE:g} m clear)",
                "x",
            )

    def place(self, name: str, x: float, y: float, yaw: float) -> None:
        """Stand ``name`` on the floor at (x, y, yaw) (checked: :meth:`check`)."""
        _, (_, _, hz) = world.OBSTACLES[name]
        quat = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        self._set(name, np.array([x, y, hz]), quat)

    def park(self, name: str) -> None:
        """Put ``name`` away below the floor, where nothing sees or touches it."""
        self._set(name, np.array(world.obstacle_pose("", name)), np.array([1.0, 0.0, 0.0, 0.0]))

    def _set(self, name: str, pos: np.ndarray, quat: np.ndarray) -> None:
        """Hand the pose to the loop and wait (at most APPLY_TIMEOUT_S) until it is set."""
        with self._applied:
            self._pending[name] = (pos, quat)
            self._applied.wait_for(lambda: name not in self._pending, APPLY_TIMEOUT_S)

    def apply(self) -> None:
        """In the loop, between physics steps: set the pending poses."""
        if not self._pending:
            return
        with self._applied:
            for name, (pos, quat) in self._pending.items():
                i = self.mocap[name]
                self.d.mocap_pos[i] = pos
                self.d.mocap_quat[i] = quat
            self._pending.clear()
            self._applied.notify_all()

    def pose(self, name: str) -> tuple[float, float, float]:
        """(x, y, z) of ``name``'s centre now."""
        p = self.d.mocap_pos[self.mocap[name]]
        return float(p[0]), float(p[1]), float(p[2])
