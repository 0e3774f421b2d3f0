"""The robot as URDF, for the tools that read URDF (RViz, Foxglove, robot_state_publisher,
MoveIt, Pinocchio, yourdfpy).

Generated from the one description: the MJCF that :func:`gateway.robot.mjcf.mjcf` writes
from it is compiled by MuJoCo (which resolves every default, frame and inertia), and
each body becomes a link, each joint a joint, each site a frame:

* links are the description's bodies (``base`` is ``base_link``, under the root
  ``base_footprint``), with their mass, centre of mass and principal inertia (the
  inertial frame's orientation as ``rpy``), and their shapes, visual and collision
  alike: boxes and spheres as they are, a capsule as a cylinder and two spheres (URDF
  has no capsule);
* joints keep their names: the 20 interface joints exactly as the document spells
  them, the hand and gripper joints prefixed ``left_`` / ``right_``; limits are the
  description's (range, velocity, effort); a finger's distal joint and the gripper's
  second finger follow their leader as ``<mimic>`` (MuJoCo's joint equalities);
* sites are fixed frames (links with no mass): ``imu_chassis_link``,
  ``laser_forward_link``, ``laser_back_link``, ``left_ft``/``right_ft`` (the wrist
  sensors), ``left_tcp``/``right_tcp``, ``torso``, ``left_eye``/``right_eye`` and the
  tools' tips: the frames of docs/frames.md, and any a camera or sensor adds.

:class:`FrameTree` is the same tree as data: what ``tf`` and ``tf_static`` publish.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from schemas import JOINT_NAMES

from . import parts
from .description import BY_JOINT
from .mjcf import mjcf
from .parts import Tool

ROOT: Final = "base_footprint"
BASE: Final = "base_link"


@dataclass(frozen=True)
class Joint:
    """One edge of the tree: ``child`` at ``xyz``/``quat`` (w, x, y, z) in ``parent``,
    moved by ``kind`` (``revolute``, ``prismatic`` or ``fixed``) about/along ``axis``."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0
    mimic: tuple[str, float, float] | None = None  # (leader, multiplier, offset)


@dataclass(frozen=True)
class Inertial:
    mass: float
    xyz: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    inertia: tuple[float, float, float]


@dataclass(frozen=True)
class Shape:
    kind: str  # box, sphere, cylinder
    xyz: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    size: tuple[float, ...]  # box: full extents; sphere: (r,); cylinder: (r, length)


def _t3(a: np.ndarray) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


def _t4(a: np.ndarray) -> tuple[float, float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]), float(a[3]))


def _name(m: mujoco.MjModel, obj: int, i: int) -> str:
    return str(mujoco.mj_id2name(m, obj, i) or "")


def _link_name(body: str) -> str:
    return BASE if body == "base" else body


class FrameTree:
    """The robot's links, joints, inertias, shapes and frames for a pair of tools."""

    def __init__(self, tools: tuple[Tool, Tool] = ("hand", "hand")) -> None:
        self.tools = tools
        m = mujoco.MjModel.from_xml_string(mjcf(tools=tools))
        base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")
        bodies = [b for b in range(m.nbody) if self._under(m, b, base)]
        self.links: list[str] = [ROOT, *(_link_name(_name(m, 1, b)) for b in bodies)]
        self.inertials: dict[str, Inertial] = {}
        self.shapes: dict[str, list[Shape]] = {}
        self.joints: list[Joint] = [
            Joint(f"{BASE}_joint", "fixed", ROOT, BASE, (0, 0, 0), (1, 0, 0, 0))
        ]
        mimic = self._mimics(m)
        effort = self._efforts(m)
        for b in bodies:
            link = _link_name(_name(m, mujoco.mjtObj.mjOBJ_BODY, b))
            self.inertials[link] = Inertial(
                float(m.body_mass[b]),
                _t3(m.body_ipos[b]),
                _t4(m.body_iquat[b]),
                _t3(m.body_inertia[b]),
            )
            self.shapes[link] = self._shapes(m, b)
            if b != base:
                self.joints.append(self._joint(m, b, mimic, effort))
        for s in range(m.nsite):
            b = int(m.site_bodyid[s])
            name = _name(m, mujoco.mjtObj.mjOBJ_SITE, s)
            if b not in bodies or name == ROOT:
                continue
            self.links.append(name)
            self.joints.append(
                Joint(
                    f"{name}_joint",
                    "fixed",
                    _link_name(_name(m, mujoco.mjtObj.mjOBJ_BODY, b)),
                    name,
                    _t3(m.site_pos[s]),
                    _t4(m.site_quat[s]),
                )
            )

    @staticmethod
    def _under(m: mujoco.MjModel, b: int, root: int) -> bool:
        while b > 0:
            if b == root:
                return True
            b = int(m.body_parentid[b])
        return False

    @staticmethod
    def _mimics(m: mujoco.MjModel) -> dict[str, tuple[str, float, float]]:
        out = {}
        for e in range(m.neq):
            if m.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT:
                follower = _name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.eq_obj1id[e]))
                leader = _name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.eq_obj2id[e]))
                c = m.eq_data[e]
                out[follower] = (leader, float(c[1]), float(c[0]))
        return out

    @staticmethod
    def _efforts(m: mujoco.MjModel) -> dict[str, float]:
        out = {}
        for a in range(m.nu):
            j = int(m.actuator_trnid[a, 0])
            out[_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)] = float(abs(m.actuator_ctrlrange[a, 1]))
        return out

    def _joint(
        self,
        m: mujoco.MjModel,
        b: int,
        mimic: dict[str, tuple[str, float, float]],
        effort: dict[str, float],
    ) -> Joint:
        child = _link_name(_name(m, mujoco.mjtObj.mjOBJ_BODY, b))
        parent = _link_name(_name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.body_parentid[b])))
        xyz, quat = _t3(m.body_pos[b]), _t4(m.body_quat[b])
        if m.body_jntnum[b] == 0:
            return Joint(f"{child}_joint", "fixed", parent, child, xyz, quat)
        j = int(m.body_jntadr[b])
        name = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        kind = "prismatic" if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE else "revolute"
        lead = mimic.get(name)
        key = lead[0] if lead else name
        if name in BY_JOINT:
            vel, eff = BY_JOINT[name].velocity, BY_JOINT[name].effort
        elif kind == "prismatic":
            vel, eff = parts.GRIPPER_SPEED, effort.get(key, parts.GRIPPER_FORCE)
        else:
            vel, eff = parts.HAND_SPEED, effort.get(key, 0.5)
        lo, hi = (float(x) for x in m.jnt_range[j])
        return Joint(
            name, kind, parent, child, xyz, quat, _t3(m.jnt_axis[j]), lo, hi, vel, eff, lead
        )

    @staticmethod
    def _shapes(m: mujoco.MjModel, b: int) -> list[Shape]:
        out = []
        for g in range(int(m.body_geomadr[b]), int(m.body_geomadr[b] + m.body_geomnum[b])):
            t, size = m.geom_type[g], m.geom_size[g]
            pos, quat = m.geom_pos[g], m.geom_quat[g]
            if t == mujoco.mjtGeom.mjGEOM_BOX:
                out.append(Shape("box", _t3(pos), _t4(quat), tuple(float(2 * s) for s in size)))
            elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
                out.append(Shape("sphere", _t3(pos), _t4(quat), (float(size[0]),)))
            elif t in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
                r, half = float(size[0]), float(size[1])
                out.append(Shape("cylinder", _t3(pos), _t4(quat), (r, 2 * half)))
                if t == mujoco.mjtGeom.mjGEOM_CAPSULE:  # the two round ends
                    z = _rotate(quat, (0.0, 0.0, half))
                    for sign in (1.0, -1.0):
                        out.append(Shape("sphere", _t3(pos + sign * z), (1, 0, 0, 0), (r,)))
        return out

    # --- transforms ----------------------------------------------------------------------

    @property
    def movable(self) -> list[Joint]:
        return [j for j in self.joints if j.kind != "fixed"]

    @property
    def fixed(self) -> list[Joint]:
        return [j for j in self.joints if j.kind == "fixed"]

    @staticmethod
    def transform(j: Joint, q: float) -> tuple[np.ndarray, np.ndarray]:
        """``child`` in ``parent`` at joint value ``q``: (translation, quaternion x, y, z, w).

        Revolute: T = T_origin · Rot(axis, q); prismatic: T = T_origin · Trans(axis q).
        """
        r0 = np.asarray(j.quat, dtype=float)  # w, x, y, z
        t = np.asarray(j.xyz, dtype=float)
        r = r0
        if j.kind == "revolute":
            axis = np.asarray(j.axis, dtype=float)
            turn = np.zeros(4)
            mujoco.mju_axisAngle2Quat(turn, axis / np.linalg.norm(axis), q * np.linalg.norm(axis))
            r = np.zeros(4)
            mujoco.mju_mulQuat(r, r0, turn)
        elif j.kind == "prismatic":
            t = t + _rotate(r0, np.asarray(j.axis, dtype=float) * q)
        return t, np.roll(r, -1)  # x, y, z, w


def _rotate(quat: object, v: object) -> np.ndarray:
    """``v`` rotated by the unit quaternion ``quat`` (w, x, y, z), with MuJoCo's own
    routine (scipy's Rotation cost its import, a second of ``rgw urdf``'s start)."""
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=float), np.asarray(quat, dtype=float))
    return out


def _rpy(quat: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """URDF's roll, pitch, yaw (fixed axes x, y, z) of a quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    sp = 2.0 * (w * y - z * x)
    if abs(sp) >= 1.0 - 1e-12:  # pitch at +-90 deg: roll and yaw share one axis
        return 0.0, math.copysign(math.pi / 2, sp), -2.0 * math.atan2(x, w) * math.copysign(1, sp)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, math.asin(sp), yaw


def _origin(xyz: tuple[float, ...], quat: tuple[float, float, float, float]) -> str:
    rpy = _rpy(quat)
    return (
        f'<origin xyz="{" ".join(f"{v:.9g}" for v in xyz)}" '
        f'rpy="{" ".join(f"{v:.9g}" for v in rpy)}"/>'
    )


def _geometry(s: Shape) -> str:
    if s.kind == "box":
        return f'<box size="{" ".join(f"{v:.9g}" for v in s.size)}"/>'
    if s.kind == "sphere":
        return f'<sphere radius="{s.size[0]:.9g}"/>'
    return f'<cylinder radius="{s.size[0]:.9g}" length="{s.size[1]:.9g}"/>'


def urdf(tools: tuple[Tool, Tool] = ("hand", "hand"), tree: FrameTree | None = None) -> str:
    """The URDF of the robot with ``tools`` on its wrists (left, right)."""
    tree = tree or FrameTree(tools)
    out = [
        '<?xml version="1.0"?>',
        "<!-- generated from gateway/robot/description.py by `rgw urdf`; do not edit -->",
        f"<robot name={quoteattr('robot_gateway_humanoid')}>",
        '  <material name="robot"><color rgba="0.75 0.77 0.8 1"/></material>',
    ]
    for link in tree.links:
        inertial = tree.inertials.get(link)
        shapes = tree.shapes.get(link, [])
        if inertial is None and not shapes:
            out.append(f"  <link name={quoteattr(link)}/>")
            continue
        out.append(f"  <link name={quoteattr(link)}>")
        if inertial is not None:
            ixx, iyy, izz = inertial.inertia
            out += [
                "    <inertial>",
                f"      {_origin(inertial.xyz, inertial.quat)}",
                f'      <mass value="{inertial.mass:.9g}"/>',
                f'      <inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" '
                f'izz="{izz:.9g}"/>',
                "    </inertial>",
            ]
        for s in shapes:
            g = _geometry(s)
            o = _origin(s.xyz, s.quat)
            out += [
                f'    <visual>{o}<geometry>{g}</geometry><material name="robot"/></visual>',
                f"    <collision>{o}<geometry>{g}</geometry></collision>",
            ]
        out.append("  </link>")
    for j in tree.joints:
        out.append(f"  <joint name={quoteattr(j.name)} type={quoteattr(j.kind)}>")
        out += [
            f"    <parent link={quoteattr(j.parent)}/>",
            f"    <child link={quoteattr(j.child)}/>",
            f"    {_origin(j.xyz, j.quat)}",
        ]
        if j.kind != "fixed":
            out += [
                f'    <axis xyz="{" ".join(f"{v:.9g}" for v in j.axis)}"/>',
                f'    <limit lower="{j.lower:.9g}" upper="{j.upper:.9g}" '
                f'velocity="{j.velocity:.9g}" effort="{j.effort:.9g}"/>',
            ]
            if j.mimic is not None:
                lead, mult, off = j.mimic
                out.append(
                    f'    <mimic joint={quoteattr(lead)} multiplier="{mult:.9g}" '
                    f'offset="{off:.9g}"/>'
                )
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def interface_joints(tree: FrameTree) -> list[str]:
    """The URDF's movable joints that are the document's 20, in the document's order."""
    names = {j.name for j in tree.movable}
    return [n for n in JOINT_NAMES if n in names]
