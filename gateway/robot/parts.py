"""The parts around the 20 joints: the swerve base, the hands, the grippers.

Each function returns MJCF fragments for the robot description to splice in, and the
constants the backend's part controllers use. ``rigid=True`` gives the same bodies with
no joints (for Pinocchio, which must see the tools' mass on the wrists, not their
fingers).

Hand: six actuated joints named as the document names them (THUMB MCP bends the thumb,
THUMB CMC swings it; INDEX, MIDDLE, RING, LITTLE MCP bend the fingers); each finger's
distal link follows its proximal one through a joint equality (q_distal = q_proximal).
Gripper: two parallel fingers on slides, the second mirroring the first, 0 % open
(FINGER_OPEN m each) to 100 % closed.
"""

from __future__ import annotations

from typing import Final, Literal

from schemas import HAND_JOINTS

Tool = Literal["hand", "gripper"]
FLANGE_END: Final = 0.06  # m, where the tools mount on the flange body (its -z)

#: Hand joints: (document name, joint suffix, range in rad, max torque Nm)
HAND: Final = (
    ("THUMB MCP", "thumb_mcp", (0.0, 1.0), 0.5),
    ("THUMB CMC", "thumb_cmc", (0.0, 1.3), 0.5),
    ("INDEX MCP", "index_mcp", (0.0, 1.5), 0.4),
    ("MIDDLE MCP", "middle_mcp", (0.0, 1.5), 0.4),
    ("RING MCP", "ring_mcp", (0.0, 1.5), 0.4),
    ("LITTLE MCP", "little_mcp", (0.0, 1.5), 0.4),
)
assert tuple(h[0] for h in HAND) == HAND_JOINTS
HAND_SPEED: Final = 2.0  # rad/s at 100 % velocity
FINGER_OPEN: Final = 0.04  # m, each gripper finger's travel
GRIPPER_FORCE: Final = 40.0  # N
GRIPPER_SPEED: Final = 0.1  # m/s


def parse_end_effector(spec: str) -> tuple[Tool, Tool]:
    """``hands``, ``grippers``, or per arm: ``left=hand,right=gripper``."""
    if spec in ("hands", "grippers"):
        t: Tool = "hand" if spec == "hands" else "gripper"
        return (t, t)
    out: dict[str, Tool] = {}
    for part in spec.split(","):
        side, _, tool = part.partition("=")
        if side.strip() not in ("left", "right") or tool.strip() not in ("hand", "gripper"):
            raise ValueError(
                f"end effector {spec!r}: use hands, grippers or "
                "left=hand|gripper,right=hand|gripper"
            )
        out[side.strip()] = tool.strip()  # type: ignore[assignment]
    return (out.get("left", "hand"), out.get("right", "hand"))


def _j(name: str, kind: str, axis: str, rng: tuple[float, float], rigid: bool) -> str:
    if rigid:
        return ""
    return (
        f'<joint name="{name}" type="{kind}" axis="{axis}" range="{rng[0]:g} {rng[1]:g}" '
        'armature="0.002" damping="0.02"/>'
    )


def hand(side: str, rigid: bool = False) -> str:
    """A palm and five fingers on the flange of ``side``."""
    p = f"{side}_hand"
    s = 1.0 if side == "left" else -1.0
    z0 = -FLANGE_END
    fingers = []
    for k, (_, suffix, rng, _) in enumerate(HAND[2:]):
        y = s * (0.03 - 0.02 * k)
        fingers.append(f"""
        <body name="{p}_{suffix}" pos="0.02 {y:g} -0.09">
          {_j(f"{p}_{suffix}", "hinge", "0 1 0", rng, rigid)}
          <inertial pos="0 0 -0.02" mass="0.02" diaginertia="4e-6 4e-6 1e-6"/>
          <geom class="robot" type="capsule" fromto="0 0 0 0 0 -0.04" size="0.008"/>
          <body name="{p}_{suffix}_distal" pos="0 0 -0.04">
            {_j(f"{p}_{suffix}_distal", "hinge", "0 1 0", rng, rigid)}
            <inertial pos="0 0 -0.015" mass="0.01" diaginertia="1e-6 1e-6 5e-7"/>
            <geom class="robot" type="capsule" fromto="0 0 0 0 0 -0.03" size="0.007"/>
          </body>
        </body>""")
    return f"""
      <body name="{p}" pos="0 0 {z0:g}">
        <inertial pos="0 0 -0.045" mass="0.4" diaginertia="4e-4 4e-4 2e-4"/>
        <geom class="robot" type="box" pos="0 0 -0.045" size="0.02 0.045 0.045"/>
        <site name="{p}_tip" pos="0.02 0 -0.17" size="0.005"/>
        <body name="{p}_thumb_base" pos="0.02 {s * 0.045:g} -0.03">
          {_j(f"{p}_thumb_cmc", "hinge", "0 0 1", HAND[1][2], rigid)}
          <inertial pos="0.01 0 0" mass="0.02" diaginertia="3e-6 3e-6 1e-6"/>
          <geom class="robot" type="capsule" fromto="0 0 0 0.02 0 0" size="0.009"/>
          <body name="{p}_thumb" pos="0.02 0 0">
            {_j(f"{p}_thumb_mcp", "hinge", "0 1 0", HAND[0][2], rigid)}
            <inertial pos="0 0 -0.015" mass="0.015" diaginertia="2e-6 2e-6 8e-7"/>
            <geom class="robot" type="capsule" fromto="0 0 0 0 0 -0.035" size="0.008"/>
          </body>
        </body>{"".join(fingers)}
      </body>"""


def hand_equalities(side: str) -> str:
    p = f"{side}_hand"
    return "\n".join(
        f'    <joint joint1="{p}_{h[1]}_distal" joint2="{p}_{h[1]}" polycoef="0 1 0 0 0"/>'
        for h in HAND[2:]
    )


def hand_actuators(side: str) -> str:
    p = f"{side}_hand"
    return "\n".join(
        f'    <motor name="{p}_{h[1]}" joint="{p}_{h[1]}" ctrlrange="{-h[3]:g} {h[3]:g}"/>'
        for h in HAND
    )


def gripper(side: str, rigid: bool = False) -> str:
    """A two-finger parallel gripper on the flange of ``side``."""
    p = f"{side}_gripper"
    rng = (0.0, FINGER_OPEN)
    return f"""
      <body name="{p}" pos="0 0 {-FLANGE_END:g}">
        <inertial pos="0 0 -0.03" mass="0.5" diaginertia="5e-4 5e-4 3e-4"/>
        <geom class="robot" type="box" pos="0 0 -0.03" size="0.025 0.06 0.03"/>
        <site name="{p}_tip" pos="0 0 -0.12" size="0.005"/>
        <body name="{p}_finger_a" pos="0 0.01 -0.06">
          {_j(f"{p}_finger_a", "slide", "0 1 0", rng, rigid)}
          <inertial pos="0 0 -0.03" mass="0.05" diaginertia="2e-5 2e-5 5e-6"/>
          <geom class="robot" type="box" pos="0 0.005 -0.035" size="0.012 0.005 0.035"
                friction="1.5 0.02 0.002"/>
        </body>
        <body name="{p}_finger_b" pos="0 -0.01 -0.06">
          {_j(f"{p}_finger_b", "slide", "0 -1 0", rng, rigid)}
          <inertial pos="0 0 -0.03" mass="0.05" diaginertia="2e-5 2e-5 5e-6"/>
          <geom class="robot" type="box" pos="0 -0.005 -0.035" size="0.012 0.005 0.035"
                friction="1.5 0.02 0.002"/>
        </body>
      </body>"""


def gripper_equalities(side: str) -> str:
    p = f"{side}_gripper"
    # stiff: under a squeeze the fingers must stay mirrored, or the part slides across
    return (
        f'    <joint joint1="{p}_finger_b" joint2="{p}_finger_a" polycoef="0 1 0 0 0" '
        'solref="0.004 1" solimp="0.99 0.999 0.001"/>'
    )


def gripper_actuators(side: str) -> str:
    p = f"{side}_gripper"
    return (
        f'    <motor name="{p}" joint="{p}_finger_a" ctrlrange="{-GRIPPER_FORCE:g} '
        f'{GRIPPER_FORCE:g}"/>'
    )


# --- the swerve base --------------------------------------------------------------------

WHEEL_RADIUS: Final = 0.08  # m
#: Module positions (x, y) in the base frame, in the document's order LF, RF, LB, RB.
MODULES: Final = (
    ("lf", 0.22, 0.18),
    ("rf", 0.22, -0.18),
    ("lb", -0.22, 0.18),
    ("rb", -0.22, -0.18),
)
DRIVE_TORQUE: Final = 12.0  # Nm per wheel
STEER_TORQUE: Final = 8.0


def base_modules() -> str:
    out = []
    for name, x, y in MODULES:
        out.append(f"""
      <body name="{name}_module" pos="{x:g} {y:g} {WHEEL_RADIUS:g}">
        <joint name="{name}_steer" type="hinge" axis="0 0 1" range="-1.5708 1.5708"
               armature="0.01" damping="0.5"/>
        <inertial pos="0 0 0" mass="1.0" diaginertia="0.002 0.002 0.002"/>
        <body name="{name}_wheel">
          <joint name="{name}_drive" type="hinge" axis="0 1 0" armature="0.01"
                 damping="0.05"/>
          <inertial pos="0 0 0" mass="1.0" diaginertia="0.003 0.003 0.003"/>
          <geom name="{name}_wheel" type="sphere" size="{WHEEL_RADIUS:g}" contype="1"
                conaffinity="2" friction="1.2 0.02 0.001" rgba="0.15 0.15 0.15 1"
                group="1"/>
        </body>
      </body>""")
    return "".join(out)


def base_actuators() -> str:
    return "\n".join(
        f'    <motor name="{n}_steer" joint="{n}_steer" ctrlrange="{-STEER_TORQUE:g} '
        f'{STEER_TORQUE:g}"/>\n'
        f'    <motor name="{n}_drive" joint="{n}_drive" ctrlrange="{-DRIVE_TORQUE:g} '
        f'{DRIVE_TORQUE:g}"/>'
        for n, _, _ in MODULES
    )


def base_sensors() -> str:
    return """    <framequat name="imu_quat" objtype="site" objname="imu_chassis_link"/>
    <gyro name="imu_gyro" site="imu_chassis_link"/>
    <accelerometer name="imu_accel" site="imu_chassis_link"/>"""
