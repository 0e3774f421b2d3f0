"""The grasp scene's box in the running simulation: ``_sim/place_box`` puts it, with its
stand, somewhere else within the right hand's reach, at rest.

A scripted demonstrator (``rgw demo script grasp``) varies the box's pose between
episodes so a policy learns to reach for where the box is, not for one spot. The box is
a free body and the stand a static geom of the world: the box's joint is set (pose,
zero velocity) and the stand's geom moved under it, between two physics steps, so the
box rests on the stand's top at once. A pose is checked before anything moves: the
scene must have the box, and (x, y) stays within :data:`REACH` of the nominal place
(``world.GRASP_BOX``), the yaw within +-pi/2 (the box is square).
"""

from __future__ import annotations

import math
import threading
from typing import Final

import mujoco
import numpy as np

from schemas import CommandError

from . import world

#: how far (m, along x and along y) the box may be placed from its nominal place
REACH: Final = 0.06
APPLY_TIMEOUT_S: Final = 2.0


class GraspBox:
    """Places the grasp scene's box and its stand; :meth:`apply` runs in the loop."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, scene: str) -> None:
        self.m, self.d, self.scene = model, data, scene
        self._pending: tuple[float, float, float] | None = None
        self._applied = threading.Condition(threading.Lock())
        if scene == "grasp":
            body = model.body("grasp_box")
            self._qpos = int(model.jnt_qposadr[body.jntadr[0]])
            self._qvel = int(model.jnt_dofadr[body.jntadr[0]])
            self._stand = int(model.geom("stand").id)

    def check(self, x: float, y: float, yaw: float) -> None:
        """Raise CommandError (field and rule) unless the box may go to (x, y, yaw)."""
        if self.scene != "grasp":
            raise CommandError(
                "not_available",
                f"this scene ({self.scene}) has no box to place: run rgw sim --scene grasp",
                "",
            )
        (bx, by, _), _, _ = world.GRASP_BOX
        for field, v, c in (("x", x, bx), ("y", y, by)):
            if not (math.isfinite(v) and abs(v - c) <= REACH + 1e-9):
                raise CommandError(
                    "out_of_range",
                    f"{field} must be within {REACH:g} m of the box's place ({c:g} m), got {v:g}",
                    field,
                )
        if not (math.isfinite(yaw) and abs(yaw) <= math.pi / 2):
            raise CommandError(
                "out_of_range", f"yaw must be in [-pi/2, pi/2] rad, got {yaw:g}", "yaw"
            )

    def place(self, x: float, y: float, yaw: float) -> None:
        """Move the box and its stand to (x, y, yaw) (checked: :meth:`check`); returns
        once the loop has done it."""
        with self._applied:
            self._pending = (x, y, yaw)
            if not self._applied.wait_for(lambda: self._pending is None, APPLY_TIMEOUT_S):
                self._pending = None
                raise CommandError("timeout", "the simulation did not run to place the box", "")

    def apply(self) -> None:
        """In the loop, between physics steps: set the pending pose."""
        if self._pending is None:
            return
        with self._applied:
            if self._pending is None:
                return
            x, y, yaw = self._pending
            (_, _, bz), half, _ = world.GRASP_BOX
            q = self.d.qpos
            q[self._qpos : self._qpos + 3] = (x, y, bz)
            q[self._qpos + 3 : self._qpos + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            self.d.qvel[self._qvel : self._qvel + 6] = 0.0
            self.m.geom_pos[self._stand] = (x, y, (bz - half) / 2)
            mujoco.mj_kinematics(self.m, self.d)
            self._pending = None
            self._applied.notify_all()

    def pose(self) -> tuple[float, float, float]:
        """(x, y, z) of the box's centre now, in the world."""
        p = np.asarray(self.d.qpos[self._qpos : self._qpos + 3])
        return float(p[0]), float(p[1]), float(p[2])
