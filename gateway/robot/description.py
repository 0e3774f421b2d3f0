"""The robot, described once: kinematics, inertia and limits of the 20 joints, the base's
box and frames, and the outline it keeps clear.

This describes the robot, not a simulation of it: the controller core, the MuJoCo
backend and any other backend read it. Both models come from here: :func:`mjcf` (in
:mod:`gateway.robot.mjcf`) writes the MuJoCo model of the robot, and Pinocchio reads the
same MJCF (``pinocchio.buildModelFromMJCF``), so the controller's kinematics and
dynamics are those of the simulated robot by construction. Every body has an explicit
inertial, so neither engine infers masses from shapes.

Frames: ``base_footprint`` on the floor under the base centre, x forward, z up. The pitch
chain ANKLE, KNEE, BUTTOCK (axes along y) ends in ``torso_link``, whose position (x, z)
and pitch angle (ry) in the base frame is the torso pose. Arms hang from the chest; each
ends in a flange body ``{side}_flange`` with a ``{side}_ft`` site (the 6-axis wrist
force/torque sensor) and a ``{side}_tcp`` site, the default tool frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from schemas import JOINT_NAMES

from ..control.limits import Limits


class DescriptionError(ValueError):
    """A link or joint of the description breaks a physical rule."""


@dataclass(frozen=True)
class Link:
    """A body and the joint that moves it relative to its parent.

    ``pos`` is the joint origin in the parent body's frame (m); ``axis`` the joint axis;
    ``com`` (m) and ``inertia`` (principal moments, kg m^2) are in the body frame;
    ``range`` (rad), ``velocity`` (rad/s), ``acceleration`` (rad/s^2), ``effort`` (Nm)
    are the joint's limits;
    ``geoms`` are capsules ``(from xyz, to xyz, radius)`` for looks and contact.
    """

    name: str
    parent: str
    joint: str
    axis: tuple[float, float, float]
    pos: tuple[float, float, float]
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    range: tuple[float, float]
    velocity: float
    effort: float
    armature: float = 0.02
    damping: float = 0.5
    acceleration: float = 0.0  # rad/s^2; 0: three times the velocity limit
    geoms: tuple[tuple[tuple[float, float, float], tuple[float, float, float], float], ...] = ()
    sites: tuple[tuple[str, tuple[float, float, float]], ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.mass <= 0:
            raise DescriptionError(f"{self.name}: mass must be > 0 kg, got {self.mass}")
        if min(self.inertia) <= 0:
            raise DescriptionError(f"{self.name}: principal inertias must be > 0")
        a, b, c = sorted(self.inertia)
        if a + b < c * (1 - 1e-9):
            raise DescriptionError(
                f"{self.name}: inertia {self.inertia} breaks the triangle "
                "inequality (I1 + I2 >= I3)"
            )
        if not self.range[0] < self.range[1]:
            raise DescriptionError(f"{self.name}: range must be increasing, got {self.range}")
        if not (-math.pi <= self.range[0] and self.range[1] <= math.pi):
            raise DescriptionError(f"{self.name}: range must lie in [-pi, pi] (document)")
        if self.velocity <= 0 or self.velocity > math.pi:
            raise DescriptionError(f"{self.name}: velocity limit must be in (0, pi] rad/s")
        if self.effort <= 0 or self.effort > 100:
            raise DescriptionError(f"{self.name}: effort limit must be in (0, 100] Nm")
        n = math.sqrt(sum(x * x for x in self.axis))
        if abs(n - 1) > 1e-9:
            raise DescriptionError(f"{self.name}: axis must be a unit vector")


def _rod(mass: float, length: float, radius: float) -> tuple[float, float, float]:
    """Principal inertias of a solid cylinder along z: (I_xx, I_yy, I_zz)."""
    side = mass * (3 * radius**2 + length**2) / 12
    return (side, side, mass * radius**2 / 2)


Y, X, Z = (0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
#: how many joints the arms, torso and neck have (the document's, in its order)
N_JOINTS: Final = len(JOINT_NAMES)

# --- the base: its box, the frames on it, and the outline navigation keeps clear --------
# What the MJCF writes (gateway.robot.mjcf), the costmap's footprint, the relative motions'
# guard (ctrl_pose, docking) and the sim's obstacle check read from here.

BASE_HEIGHT: Final = 0.35  # m, top of the base above the floor
#: the chassis box, half length and half width (m), centred on ``base_footprint``
BASE_HALF: Final = (0.30, 0.25)
BASE_HALF_HEIGHT: Final = 0.15  # m; the box spans BASE_HEIGHT - 2 * this to BASE_HEIGHT
BASE_MASS: Final = 40.0  # kg, at the box's centre
BASE_INERTIA: Final = (1.5, 1.8, 2.2)  # kg m^2, principal, about the box's centre
#: the arms and hands at home, above the base (MuJoCo's bounding boxes of their geoms in
#: the base's frame): x from, x to, half width (m). They stick out beyond the chassis
#: (the hands 0.24 m ahead of it, the elbows 0.15 m to each side), so the robot's outline
#: is the union of both boxes: a base outline alone let a hand hit the doorway's frame.
ARMS_BOX: Final = (-0.10, 0.54, 0.40)
#: the lethal radius around an obstacle for the base's centre (m): the robot's half width
#: (the arms', ARMS_BOX) and a margin (the base turns to the path before it drives); in
#: the 1 m doorway the centre then keeps within 0.07 m of its middle
ROBOT_RADIUS: Final = 0.43
#: frames on the base (sites of the MJCF, frames of the URDF and tf): name -> (x, y, z)
#: in ``base_footprint`` (m) and yaw (rad). The lidars look out front and back from the
#: box's faces; the charging contacts on the back, at the dock's contacts' height (the
#: robot backs onto the dock, its hands reach ahead of the base).
BASE_FRAMES: Final[dict[str, tuple[tuple[float, float, float], float]]] = {
    "base_footprint": ((0.0, 0.0, 0.0), 0.0),
    "imu_chassis_link": ((0.0, 0.0, 0.2), 0.0),
    "laser_forward_link": ((0.31, 0.0, 0.3), 0.0),
    "laser_back_link": ((-0.31, 0.0, 0.3), math.pi),
    "base_charging_contacts": ((-0.31, 0.0, 0.1), 0.0),
}
#: the lidars' frames (name -> x, y, yaw in ``base_footprint``): what a scan is seen from
LIDARS: Final = {
    name: (pos[0], pos[1], yaw)
    for name, (pos, yaw) in BASE_FRAMES.items()
    if name in ("laser_forward_link", "laser_back_link")
}

# --- the 20 joints ----------------------------------------------------------------------
SHANK: Final = 0.35
THIGH: Final = 0.35
PELVIS: Final = 0.08
CHEST: Final = 0.40
SHOULDER_Z: Final = 0.32  # above the waist joint
SHOULDER_Y: Final = 0.20
UPPER_ARM: Final = 0.28
FOREARM: Final = 0.26
FLANGE: Final = 0.06


def _arm(side: str) -> list[Link]:
    s = 1.0 if side == "left" else -1.0
    p = "LEFT" if side == "left" else "RIGHT"
    return [
        Link(
            f"{side}_shoulder_pitch",
            "chest",
            f"{p}_J1",
            Y,
            (0.0, s * SHOULDER_Y, SHOULDER_Z),
            1.2,
            (0, 0, 0),
            (0.002, 0.002, 0.002),
            (-3.1, 3.1),
            2.5,
            80.0,
            armature=0.1,
            geoms=(((0, -s * 0.03, 0), (0, s * 0.03, 0), 0.05),),
        ),
        Link(
            f"{side}_shoulder_roll",
            f"{side}_shoulder_pitch",
            f"{p}_J2",
            X,
            (0, s * 0.06, 0),
            1.0,
            (0, 0, -0.03),
            (0.002, 0.002, 0.001),
            (-0.3, 2.8) if side == "left" else (-2.8, 0.3),
            2.5,
            80.0,
            armature=0.1,
        ),
        Link(
            f"{side}_upper_arm",
            f"{side}_shoulder_roll",
            f"{p}_J3",
            Z,
            (0, 0, -0.06),
            2.0,
            (0, 0, -UPPER_ARM / 2 + 0.03),
            _rod(2.0, UPPER_ARM, 0.045),
            (-3.0, 3.0),
            2.5,
            60.0,
            armature=0.08,
            geoms=(((0, 0, 0), (0, 0, -UPPER_ARM + 0.06), 0.045),),
        ),
        Link(
            f"{side}_forearm",
            f"{side}_upper_arm",
            f"{p}_J4",
            Y,
            (0, 0, -UPPER_ARM + 0.06),
            1.3,
            (0, 0, -FOREARM / 2),
            _rod(1.3, FOREARM, 0.04),
            (-2.6, 0.1),
            2.5,
            60.0,
            armature=0.08,
            geoms=(((0, 0, 0), (0, 0, -FOREARM + 0.04), 0.04),),
        ),
        Link(
            f"{side}_wrist_yaw",
            f"{side}_forearm",
            f"{p}_J5",
            Z,
            (0, 0, -FOREARM + 0.04),
            0.6,
            (0, 0, -0.02),
            (0.0008, 0.0008, 0.0005),
            (-3.0, 3.0),
            3.0,
            20.0,
            armature=0.03,
        ),
        Link(
            f"{side}_wrist_pitch",
            f"{side}_wrist_yaw",
            f"{p}_J6",
            Y,
            (0, 0, -0.04),
            0.5,
            (0, 0, -0.01),
            (0.0005, 0.0005, 0.0004),
            (-1.6, 1.6),
            3.0,
            20.0,
            armature=0.03,
            geoms=(((0, -0.03, 0), (0, 0.03, 0), 0.035),),
        ),
        Link(
            f"{side}_flange",
            f"{side}_wrist_pitch",
            f"{p}_J7",
            Z,
            (0, 0, -0.02),
            0.6,
            (0, 0, -0.04),
            (0.0008, 0.0008, 0.0006),
            (-3.0, 3.0),
            3.0,
            20.0,
            armature=0.03,
            geoms=(((0, 0, 0), (0, 0, -FLANGE), 0.035),),
            sites=((f"{side}_ft", (0, 0, -FLANGE)), (f"{side}_tcp", (0, 0, -FLANGE - 0.06))),
        ),
    ]


LINKS: Final[tuple[Link, ...]] = (
    Link(
        "shank",
        "base",
        "ANKLE",
        Y,
        (0, 0, BASE_HEIGHT),
        6.0,
        (0, 0, SHANK / 2),
        _rod(6.0, SHANK, 0.08),
        (-0.6, 0.6),
        0.8,
        100.0,
        armature=0.5,
        damping=2.0,
        acceleration=1.0,
        geoms=(((0, 0, 0), (0, 0, SHANK), 0.08),),
    ),
    Link(
        "thigh",
        "shank",
        "KNEE",
        Y,
        (0, 0, SHANK),
        6.0,
        (0, 0, THIGH / 2),
        _rod(6.0, THIGH, 0.08),
        (-1.2, 1.2),
        0.8,
        100.0,
        armature=0.5,
        damping=2.0,
        acceleration=1.0,
        geoms=(((0, 0, 0), (0, 0, THIGH), 0.08),),
    ),
    Link(
        "torso_link",
        "thigh",
        "BUTTOCK",
        Y,
        (0, 0, THIGH),
        4.0,
        (0, 0, PELVIS / 2),
        (0.04, 0.03, 0.04),
        (-1.0, 1.0),
        0.8,
        100.0,
        armature=0.5,
        damping=2.0,
        acceleration=1.5,
        geoms=(((0, -0.1, PELVIS / 2), (0, 0.1, PELVIS / 2), 0.07),),
        sites=(("torso", (0, 0, PELVIS)),),
    ),
    Link(
        "chest",
        "torso_link",
        "WAIST",
        Z,
        (0, 0, PELVIS),
        10.0,
        (0, 0, CHEST / 2),
        (0.25, 0.2, 0.1),
        (-2.5, 2.5),
        1.5,
        100.0,
        armature=0.3,
        damping=2.0,
        acceleration=2.0,
        geoms=(((0, -0.14, 0.1), (0, 0.14, 0.1), 0.1), ((0, -0.16, 0.3), (0, 0.16, 0.3), 0.1)),
    ),
    Link(
        "neck",
        "chest",
        "NECK1",
        Z,
        (0, 0, CHEST),
        0.5,
        (0, 0, 0.02),
        (0.0005, 0.0005, 0.0003),
        (-1.5, 1.5),
        2.0,
        10.0,
        armature=0.02,
        geoms=(((0, 0, 0), (0, 0, 0.05), 0.03),),
    ),
    Link(
        "head",
        "neck",
        "NECK2",
        Y,
        (0, 0, 0.05),
        1.5,
        (0.02, 0, 0.06),
        (0.006, 0.006, 0.005),
        (-0.7, 0.9),
        2.0,
        10.0,
        armature=0.02,
        geoms=(((0, -0.05, 0.07), (0, 0.05, 0.07), 0.08),),
    ),
    *_arm("left"),
    *_arm("right"),
)

#: Where the robot starts and what the null-space posture term pulls towards: the torso
#: upright, arms forward with elbows and wrists bent (J6 != 0 keeps J5 and J7 apart,
#: away from the wrist singularity).
HOME: Final[dict[str, float]] = {
    "ANKLE": 0.0, "KNEE": 0.0, "BUTTOCK": 0.0, "WAIST": 0.0, "NECK1": 0.0, "NECK2": 0.2,
    "LEFT_J1": -0.3, "LEFT_J2": 0.2, "LEFT_J3": 0.0, "LEFT_J4": -1.3, "LEFT_J5": 0.0,
    "LEFT_J6": -0.6, "LEFT_J7": 0.0,
    "RIGHT_J1": -0.3, "RIGHT_J2": -0.2, "RIGHT_J3": 0.0, "RIGHT_J4": -1.3, "RIGHT_J5": 0.0,
    "RIGHT_J6": -0.6, "RIGHT_J7": 0.0,
}  # fmt: skip

BY_JOINT: Final = {link.joint: link for link in LINKS}
if tuple(BY_JOINT) != JOINT_NAMES:
    raise DescriptionError("links must come in the joint order of the document")


def limits_from_description() -> Limits:
    """The joint limits of :data:`LINKS` in the document's joint order; the jerk limit
    is 50 times the acceleration limit, and a link without an acceleration limit gets
    three times its velocity limit."""
    links = [BY_JOINT[n] for n in JOINT_NAMES]
    vel = np.array([lk.velocity for lk in links])
    acc = np.array([lk.acceleration or 3.0 * lk.velocity for lk in links])
    return Limits(
        lower=np.array([lk.range[0] for lk in links]),
        upper=np.array([lk.range[1] for lk in links]),
        velocity=vel,
        acceleration=acc,
        jerk=acc * 50.0,
        effort=np.array([lk.effort for lk in links]),
    )
