"""The MJCF of the robot, written from its description.

:func:`mjcf` is the MuJoCo model of the robot in a world (on a fixed base, or on its
swerve base with the tools' actuators), and with ``rigid=True`` the model the
controller's Pinocchio reads: the 20 joints only, the tools' mass rigid on the wrists.
"""

from __future__ import annotations

from schemas import JOINT_NAMES

from . import parts
from .cameras import RIG, camera_mjcf
from .description import (
    BASE_FRAMES,
    BASE_HALF,
    BASE_HALF_HEIGHT,
    BASE_HEIGHT,
    BASE_INERTIA,
    BASE_MASS,
    BY_JOINT,
    LINKS,
    DescriptionError,
    Link,
)
from .parts import Tool


def _v(t: tuple[float, ...]) -> str:
    return " ".join(f"{x:.6g}" for x in t)


def _body_xml(
    link: Link, children: dict[str, list[Link]], indent: int, extras: dict[str, str]
) -> list[str]:
    pad = "  " * indent
    out = [
        f'{pad}<body name="{link.name}" pos="{_v(link.pos)}">',
        f'{pad}  <joint name="{link.joint}" type="hinge" axis="{_v(link.axis)}" '
        f'range="{link.range[0]:.6g} {link.range[1]:.6g}" armature="{link.armature:g}" '
        f'damping="{link.damping:g}" actuatorfrcrange="{-link.effort:g} {link.effort:g}"/>',
        f'{pad}  <inertial pos="{_v(link.com)}" mass="{link.mass:g}" '
        f'diaginertia="{_v(link.inertia)}"/>',
    ]
    for a, b, r in link.geoms:
        out.append(
            f'{pad}  <geom class="robot" type="capsule" fromto="{_v(a)} {_v(b)}" size="{r:g}"/>'
        )
    for name, p in link.sites:
        out.append(f'{pad}  <site name="{name}" pos="{_v(p)}" size="0.01"/>')
    if link.name in extras:
        out.append(extras[link.name])
    for child in children.get(link.name, []):
        out += _body_xml(child, children, indent + 1, extras)
    out.append(f"{pad}</body>")
    return out


def robot_xml(
    indent: int = 2,
    floating: bool = False,
    tools: tuple[Tool, Tool] = ("hand", "hand"),
    rigid: bool = False,
) -> list[str]:
    """The robot's ``<body>`` tree: the base (on a free joint and four swerve modules
    when ``floating``), the 20 joints, and a tool on each flange (``rigid``: no tool
    joints, for Pinocchio)."""
    children: dict[str, list[Link]] = {}
    for link in LINKS:
        children.setdefault(link.parent, []).append(link)
    extras = {
        f"{side}_flange": (parts.hand if tool == "hand" else parts.gripper)(side, rigid)
        for side, tool in zip(("left", "right"), tools, strict=True)
    }
    pad = "  " * indent
    for cam in RIG:  # the cameras (gateway.robot.cameras) and their frames, on their bodies
        xml = camera_mjcf(cam, camera=not rigid)  # Pinocchio's model: the frames only
        extras[cam.parent] = f"{extras.get(cam.parent, '')}\n{pad}  {xml}"
    box_z = BASE_HEIGHT - BASE_HALF_HEIGHT
    hx, hy = BASE_HALF
    out = [
        f'{pad}<body name="base" pos="0 0 0">',
        *([f'{pad}  <freejoint name="base"/>'] if floating else []),
        f'{pad}  <inertial pos="0 0 {box_z:g}" mass="{BASE_MASS:g}" '
        f'diaginertia="{_v(BASE_INERTIA)}"/>',
        f'{pad}  <geom class="robot" type="box" pos="0 0 {box_z:g}" '
        f'size="{hx:g} {hy:g} {BASE_HALF_HEIGHT:g}"/>',
    ]
    for name, (pos, yaw) in BASE_FRAMES.items():
        if name == "base_charging_contacts":
            continue  # the floating base's alone (the sim's charging check), below
        turn = f' euler="0 0 {yaw:.8f}"' if yaw else ""
        out.append(f'{pad}  <site name="{name}" pos="{_v(pos)}"{turn} size="0.01"/>')
    if floating:
        pos, _ = BASE_FRAMES["base_charging_contacts"]
        out.append(f'{pad}  <site name="base_charging_contacts" pos="{_v(pos)}" size="0.02"/>')
        out.append(parts.base_modules())
    if "base" in extras:
        out.append(extras["base"])
    for child in children["base"]:
        out += _body_xml(child, children, indent + 1, extras)
    out.append(f"{pad}</body>")
    return out


def mjcf(
    world: str = "",
    timestep: float = 0.001,
    floating: bool = False,
    tools: tuple[Tool, Tool] = ("hand", "hand"),
    rigid: bool = False,
) -> str:
    """The MJCF of the robot in ``world`` (extra worldbody XML): on a fixed base, or on
    its swerve base (``floating``) with the IMU and the tools' actuators; ``rigid``
    leaves out every joint but the 20 (the model the controller's Pinocchio reads)."""
    if not 1e-4 <= timestep <= 0.01:
        raise DescriptionError(f"timestep must be in [1e-4, 1e-2] s, got {timestep}")
    motors = "\n".join(
        f'    <motor name="{n}" joint="{n}" ctrlrange="{-BY_JOINT[n].effort:g} '
        f'{BY_JOINT[n].effort:g}"/>'
        for n in JOINT_NAMES
    )
    sensors = "\n".join(
        f'    <force name="{s}_force" site="{s}_ft"/>\n'
        f'    <torque name="{s}_torque" site="{s}_ft"/>'
        for s in ("left", "right")
    )
    body = "\n".join(robot_xml(floating=floating, tools=tools, rigid=rigid))
    extra_act, extra_sensors, equalities = "", "", ""
    if not rigid:
        acts, eqs = [], []
        for side, tool in zip(("left", "right"), tools, strict=True):
            acts.append((parts.hand_actuators if tool == "hand" else parts.gripper_actuators)(side))
            eqs.append(
                (parts.hand_equalities if tool == "hand" else parts.gripper_equalities)(side)
            )
        if floating:
            acts.append(parts.base_actuators())
            extra_sensors = parts.base_sensors()
        extra_act = "\n".join(acts)
        equalities = "  <equality>\n" + "\n".join(eqs) + "\n  </equality>"
    return f"""<mujoco model="robot-gateway humanoid">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep:g}" integrator="Euler"/>
  <default>
    <default class="robot">
      <geom contype="1" conaffinity="2" rgba="0.75 0.77 0.8 1" density="0" group="1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" castshadow="false"/>
    <geom name="floor" type="plane" size="20 20 0.1" contype="2" conaffinity="1"
          rgba="0.55 0.55 0.5 1"/>
{body}
{world}
  </worldbody>
  <actuator>
{motors}
{extra_act}
  </actuator>
{equalities}
  <sensor>
{sensors}
{extra_sensors}
  </sensor>
</mujoco>
"""
