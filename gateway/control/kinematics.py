"""Kinematics and dynamics of the robot, from Pinocchio, with the tool frames.

Poses of the arms are ``[x, y, z, qw, qx, qy, qz]`` of the tool frame (TCP) in the base
frame. The TCP is set relative to the wrist flange (the force/torque sensor frame) by
``TcpPrimary`` / ``TcpSecondary``; by default it is the flange itself.

Inverse kinematics (:meth:`Kinematics.ik`) is damped least squares with a null-space
posture term: with ``e`` the 6D pose error (position, then rotation log in the base
frame) and ``J`` the arm's 6x7 Jacobian at the TCP,

    dq = J^T (J J^T + lambda^2 I)^-1 (k e) + (I - J^+ J) k0 (q_home - q)

clamped to the joint limits. The torso pose is the planar pose [x, z, ry] of
``torso_link`` (the end of the ANKLE, KNEE, BUTTOCK pitch chain), solved in closed form.
"""

from __future__ import annotations

import copy
import math
import os
import tempfile
from dataclasses import dataclass
from typing import Final

import numpy as np
import pinocchio as pin

from schemas import JOINT_NAMES, MOTION_GROUPS

ARMS: Final = ("left", "right")
_EYE6: Final = np.eye(6)
ARM_GROUP: Final = {"left": "Primary", "right": "Secondary"}
ARM_IDX: Final = {
    side: np.array([JOINT_NAMES.index(n) for n in MOTION_GROUPS[group]])
    for side, group in ARM_GROUP.items()
}
TORSO_IDX: Final = np.array([0, 1, 2])
#: The arms' joints are contiguous: slices index them without copies.
ARM_SLICE: Final = {side: slice(int(idx[0]), int(idx[-1]) + 1) for side, idx in ARM_IDX.items()}


class KinematicsError(ValueError):
    """A pose or argument the kinematics cannot use."""


def pose_to_se3(p: np.ndarray | list[float]) -> pin.SE3:
    """[x, y, z, qw, qx, qy, qz] (quaternion normalised) to an SE3."""
    if len(p) != 7:
        raise KinematicsError(f"a pose has 7 values [x, y, z, qw, qx, qy, qz], got {len(p)}")
    w, x, y, z = p[3], p[4], p[5], p[6]
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 1e-9:
        raise KinematicsError("quaternion has zero norm")
    q = pin.Quaternion(w / n, x / n, y / n, z / n)
    return pin.SE3(q.matrix(), np.array(p[:3], dtype=float))


def se3_to_pose(T: pin.SE3) -> list[float]:
    q = pin.Quaternion(T.rotation)
    if q.w < 0:  # one sign, so feedback does not flip
        q = pin.Quaternion(-q.w, -q.x, -q.y, -q.z)
    t = T.translation
    return [float(t[0]), float(t[1]), float(t[2]), float(q.w), float(q.x), float(q.y), float(q.z)]


def pose_error(T: pin.SE3, target: pin.SE3) -> np.ndarray:
    """6D error (target - current): position, then rotation log, in the base frame."""
    e = np.empty(6)
    e[:3] = target.translation - T.translation
    e[3:] = pin.log3(target.rotation @ T.rotation.T)
    return e


@dataclass
class IKResult:
    q: np.ndarray
    error: float  # norm of the final position error, m
    rot_error: float  # norm of the final rotation error, rad
    sigma_min: float  # smallest singular value of J at the solution


class Kinematics:
    """Pinocchio model of the robot, built from the same MJCF as the simulation."""

    def __init__(self, mjcf_xml: str, home: np.ndarray) -> None:
        fd, path = tempfile.mkstemp(suffix=".xml")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(mjcf_xml)
            self.model = pin.buildModelFromMJCF(path)
        finally:
            os.unlink(path)
        if [self.model.names[i] for i in range(1, self.model.njoints)] != list(JOINT_NAMES):
            raise KinematicsError("the model's joints are not the document's 20, in order")
        self.data = self.model.createData()
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.effort = self.model.effortLimit.copy()
        self.home = np.asarray(home, dtype=float)
        self._ft = {s: self.model.getFrameId(f"{s}_ft") for s in ARMS}
        self._tool: dict[str, int] = {}
        for s in ARMS:
            ft = self.model.frames[self._ft[s]]
            self._tool[s] = self.model.addFrame(
                pin.Frame(f"{s}_tool", ft.parentJoint, ft.placement, pin.FrameType.OP_FRAME)
            )
        self.data = self.model.createData()
        self._lower_tri = np.tril_indices(self.model.nv, -1)
        self._moving: pin.Model | None = None  # the model under the base's g - a
        self._moving_data: pin.Data | None = None
        self.last_rot_error = 0.0  # rotation error before the last IK step (rad)
        self._torso = self.model.getFrameId("torso")
        self._tcp = {s: pin.SE3.Identity() for s in ARMS}
        # the planar torso chain, for the closed-form solution
        z0 = self.model.jointPlacements[1].translation[2]
        self._z0 = float(z0)
        self._l1 = float(self.model.jointPlacements[2].translation[2])
        self._l2 = float(self.model.jointPlacements[3].translation[2])
        self._l3 = float(self.model.frames[self._torso].placement.translation[2])

    def clone(self) -> Kinematics:
        """The same model (and tool frames) with data of its own, for another thread."""
        other = copy.copy(self)
        other.data = self.model.createData()
        return other

    # --- tool frames ---------------------------------------------------------------

    def set_tcp(self, side: str, pose: list[float] | tuple[float, ...]) -> None:
        """The tool frame of ``side`` relative to its flange: [x, y, z, qw, qx, qy, qz]."""
        T = pose_to_se3(list(pose))
        self._tcp[side] = T
        ft = self.model.frames[self._ft[side]]
        self.model.frames[self._tool[side]].placement = ft.placement * T

    def tcp(self, side: str) -> list[float]:
        return se3_to_pose(self._tcp[side])

    # --- the workspace ---------------------------------------------------------------

    def shoulder(self, side: str) -> np.ndarray:
        """The origin of the arm's first joint in the base frame (after :meth:`forward`)."""
        j = int(ARM_IDX[side][0]) + 1  # Pinocchio's joint 0 is the universe
        return np.asarray(self.data.oMi[j].translation).copy()

    def reach(self, side: str) -> float:
        """How far the tool frame can be from the shoulder (m): the sum of the arm's link
        offsets and the tool's, an upper bound that a stretched arm approaches."""
        idx = ARM_IDX[side]
        links = sum(
            float(np.linalg.norm(self.model.jointPlacements[int(j) + 1].translation))
            for j in idx[1:]
        )
        tool = float(np.linalg.norm(self.model.frames[self._tool[side]].placement.translation))
        return links + tool

    # --- forward ---------------------------------------------------------------------

    def forward(self, q: np.ndarray) -> None:
        """Update every frame for ``q`` (call before the *_pose readers)."""
        pin.framesForwardKinematics(self.model, self.data, q)

    def tool_se3(self, side: str) -> pin.SE3:
        return self.data.oMf[self._tool[side]]

    def ee_pose(self, q: np.ndarray) -> list[float]:
        """Both tool poses, left then right (14 values)."""
        self.forward(q)
        return se3_to_pose(self.tool_se3("left")) + se3_to_pose(self.tool_se3("right"))

    def torso_pose(self, q: np.ndarray) -> list[float]:
        """[x, z, ry] of ``torso_link`` in the base frame, from the full model."""
        self.forward(q)
        T = self.data.oMf[self._torso]
        ry = math.atan2(T.rotation[0, 2], T.rotation[2, 2])
        return [float(T.translation[0]), float(T.translation[2]), ry]

    def jacobian(self, q: np.ndarray, side: str) -> np.ndarray:
        """6x20 Jacobian of the tool frame, base-aligned (linear, then angular)."""
        return pin.computeFrameJacobian(
            self.model, self.data, q, self._tool[side], pin.LOCAL_WORLD_ALIGNED
        )

    # --- dynamics --------------------------------------------------------------------

    def set_base_gravity(self, acc: np.ndarray) -> None:
        """The base's acceleration (f, w') (6 values, base frame), which
        :meth:`base_gravity` takes as gravity (:mod:`gateway.control.inertial`)."""
        if self._moving is None:  # a model of its own: the clones keep standard gravity
            self._moving = self.model.copy()
            self._moving_data = self._moving.createData()
        self._moving.gravity.linear = -acc[:3]
        self._moving.gravity.angular = -acc[3:]

    def base_gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) with the base's acceleration :meth:`set_base_gravity` set as gravity
        (standard gravity until then): what holding still takes on the moving base."""
        if self._moving is None:
            return self.gravity(q)
        return pin.computeGeneralizedGravity(self._moving, self._moving_data, q)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self.data, q)

    def mass(self, q: np.ndarray) -> np.ndarray:
        """The joint-space inertia matrix (symmetric; Pinocchio fills the upper half)."""
        M = pin.crba(self.model, self.data, q)
        M[self._lower_tri] = M.T[self._lower_tri]
        return M

    def nle(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques."""
        return pin.nonLinearEffects(self.model, self.data, q, v)

    def coriolis_t_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v)^T v, for the momentum observer."""
        C = pin.computeCoriolisMatrix(self.model, self.data, q, v)
        return C.T @ v

    # --- inverse ---------------------------------------------------------------------

    def ik_step(
        self,
        q: np.ndarray,
        side: str,
        target: pin.SE3,
        damping: float = 2e-3,
        posture: float = 0.05,
        max_step: float = 0.2,
    ) -> float:
        """One damped least-squares step of the arm ``side`` towards ``target``, in place
        on ``q`` (joint limits kept, each joint moving at most ``max_step`` rad); returns
        the position error before the step (m)."""
        return self.ik_steps(q, {side: target}, damping, posture, max_step)

    def ik_steps(
        self,
        q: np.ndarray,
        targets: dict[str, pin.SE3],
        damping: float = 2e-3,
        posture: float = 0.05,
        max_step: float = 0.2,
    ) -> float:
        """:meth:`ik_step` for one or both arms from one kinematics pass (the arms share
        no joint); returns the largest position error before the step (m)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        worst = 0.0
        for side, target in targets.items():
            sl = ARM_SLICE[side]
            fid = self._tool[side]
            e = pose_error(data.oMf[fid], target)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, sl]
            z = posture * (self.home[sl] - q[sl])
            # one solve for the task and the posture's projection; with a small damping
            # the projector hardly leaks the posture into the task (a large one would
            # leave a steady pose error)
            rhs = np.empty((6, 2))
            rhs[:, 0] = e
            rhs[:, 1] = J @ z
            sol = np.linalg.solve(J @ J.T + damping * damping * _EYE6, rhs)
            dq = J.T @ (sol[:, 0] - sol[:, 1]) + z
            np.minimum(dq, max_step, out=dq)
            np.maximum(dq, -max_step, out=dq)
            qa = q[sl]
            qa += dq
            np.minimum(qa, self.upper[sl], out=qa)
            np.maximum(qa, self.lower[sl], out=qa)
            n = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            worst = max(worst, n)
            self.last_rot_error = max(
                self.last_rot_error if len(targets) > 1 else 0.0,
                math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]),
            )
        return worst

    def ik(
        self, q0: np.ndarray, side: str, target: pin.SE3, iters: int = 200, tol: float = 1e-6
    ) -> IKResult:
        """Solve the arm ``side`` for the tool pose ``target``, from ``q0``."""
        q = q0.copy()
        for _ in range(iters):
            # the errors are those before the step: once they are small, one more step
            # and the solution is there
            if self.ik_step(q, side, target) < tol and self.last_rot_error < 10 * tol:
                break
        self.forward(q)
        e = pose_error(self.tool_se3(side), target)
        J = self.jacobian(q, side)[:, ARM_IDX[side]]
        sv = np.linalg.svd(J, compute_uv=False)
        return IKResult(
            q, float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:])), float(sv[-1])
        )

    def torso_ik(self, x: float, z: float, ry: float, q_near: np.ndarray) -> np.ndarray | None:
        """Joint angles (ANKLE, KNEE, BUTTOCK) for torso pose [x, z, ry], the solution
        nearest ``q_near``; None when out of reach."""
        l1, l2, l3 = self._l1, self._l2, self._l3
        wx, wz = x - l3 * math.sin(ry), z - self._z0 - l3 * math.cos(ry)
        d2 = wx * wx + wz * wz
        c = (d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        if not -1.0 <= c <= 1.0:
            return None
        best: np.ndarray | None = None
        for sign in (1.0, -1.0):
            q1 = sign * math.acos(c)
            q0 = math.atan2(wx, wz) - math.atan2(l2 * math.sin(q1), l1 + l2 * math.cos(q1))
            q2 = ry - q0 - q1
            sol = np.array([q0, q1, q2])
            lo, hi = self.lower[TORSO_IDX], self.upper[TORSO_IDX]
            if np.any(sol < lo - 1e-9) or np.any(sol > hi + 1e-9):
                continue
            if best is None or np.linalg.norm(sol - q_near) < np.linalg.norm(best - q_near):
                best = sol
        return best
