"""The worlds the robot lives in: a room with walls, a doorway, furniture, a table with
objects to grasp and a charging dock.

Scenes: ``room`` (the robot in the middle of the room, nothing within arm's reach),
``grasp`` (the room, plus a slim stand, narrower than the box so fingers can close
under it, with a box by the right hand) and ``obstacles`` (the room with some of the
OBSTACLES standing in it, things the reference map does not have). World
geoms are in geom group 0 and the robot's in group 1, so the lidars see only the world.
Walls are 2.5 m high; the room spans x in [-3, 5] m and y in [-3, 3] m.

Every scene has the OBSTACLES, as mocap bodies (MuJoCo moves them at once, the physics
does not push them; they collide with the robot and the lidars see them): parked below
the floor, out of sight and touching nothing, unless the scene stands them in the room;
``_sim/place_obstacle`` places, moves or parks one while the robot drives
(:mod:`.obstacles`). Mocap bodies are not welded to the world, so the reference map
(:mod:`.reference_map`) never has them.
"""

from __future__ import annotations

import math
from typing import Final

SCENES: Final = ("room", "grasp", "obstacles")

#: Walls as (name, centre x, centre y, half length x, half length y).
WALLS: Final = (
    ("wall_front", 5.0, 0.0, 0.05, 3.0),
    ("wall_back", -3.0, 0.0, 0.05, 3.0),
    ("wall_left", 1.0, 3.0, 4.0, 0.05),
    ("wall_right", 1.0, -3.0, 4.0, 0.05),
    # an inner wall across the room at x = 3 with a 1 m doorway at y in [-0.5, 0.5]
    ("wall_inner_left", 3.0, 1.75, 0.05, 1.25),
    ("wall_inner_right", 3.0, -1.75, 0.05, 1.25),
)
WALL_HEIGHT: Final = 2.5
TABLE: Final = (1.8, 1.6, 0.4, 0.6, 0.75)  # centre x, y, half x, half y, height
#: the charger against the back wall: its centre (x, y); a box 0.2 m deep, 0.5 m wide and
#: 0.4 m high (above the lidars' plane at 0.3 m, so they see its face), facing +x
DOCK: Final = (-2.85, -2.0)
DOCK_HALF: Final = (0.1, 0.25, 0.2)
#: The grasp scene's box: centre (x, y, z) in m, half size, mass kg.
GRASP_BOX: Final = ((0.35, -0.25, 0.90), 0.02, 0.1)
#: The room's inside (x0, y0, x1, y1) in m, between the walls' faces.
ROOM_INSIDE: Final = (-2.95, -2.95, 4.95, 2.95)
#: Obstacles the map does not have: name -> (MuJoCo geom type, half sizes x, y, z in m;
#: a cylinder's are radius, radius, half height).
OBSTACLES: Final = {
    "box_0": ("box", (0.2, 0.2, 0.3)),
    "box_1": ("box", (0.2, 0.2, 0.3)),
    "box_2": ("box", (0.2, 0.2, 0.3)),
    "crate": ("box", (0.4, 0.2, 0.35)),
    "pillar": ("cylinder", (0.1, 0.1, 0.6)),
}
#: Where a parked obstacle waits: below the floor (z = PARK_Z), seen by nothing.
PARK_Z: Final = -5.0
#: The obstacles the ``obstacles`` scene stands in the room: name -> (x, y, yaw). box_0
#: is on the straight line from the start pose to the doorway; the way to the dock
#: stays clear.
SCENE_OBSTACLES: Final = {
    "obstacles": {
        "box_0": (1.6, 0.1, 0.0),
        "box_1": (-1.4, 1.3, 0.3),
        "crate": (4.0, 1.6, 0.0),
        "pillar": (-0.4, 1.9, 0.0),
    }
}


def obstacle_pose(scene: str, name: str) -> tuple[float, float, float]:
    """Where ``name`` is when ``scene`` starts: (x, y, z) of its centre."""
    _, (_, _, hz) = OBSTACLES[name]
    placed = SCENE_OBSTACLES.get(scene, {}).get(name)
    if placed is None:
        return (0.0, 0.0, PARK_Z - 2 * hz)
    return (placed[0], placed[1], hz)


def _obstacles(scene: str) -> list[str]:
    out = []
    for name, (kind, (hx, hy, hz)) in OBSTACLES.items():
        x, y, z = obstacle_pose(scene, name)
        yaw = SCENE_OBSTACLES.get(scene, {}).get(name, (0.0, 0.0, 0.0))[2]
        size = f"{hx:g} {hz:g}" if kind == "cylinder" else f"{hx:g} {hy:g} {hz:g}"
        out.append(
            f'    <body name="obstacle_{name}" mocap="true" pos="{x:g} {y:g} {z:g}" '
            f'quat="{math.cos(yaw / 2):g} 0 0 {math.sin(yaw / 2):g}">\n'
            f'      <geom name="{name}" type="{kind}" size="{size}" rgba="0.8 0.35 0.2 1" '
            'contype="2" conaffinity="1"/>\n    </body>'
        )
    return out


def _wall(name: str, x: float, y: float, hx: float, hy: float) -> str:
    h = WALL_HEIGHT / 2
    return (
        f'    <geom name="{name}" type="box" pos="{x:g} {y:g} {h:g}" '
        f'size="{hx:g} {hy:g} {h:g}" rgba="0.85 0.83 0.78 1" contype="2" conaffinity="1"/>'
    )


def scene(name: str = "room") -> str:
    if name not in SCENES:
        raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {name!r}")
    tx, ty, thx, thy, th = TABLE
    parts = [_wall(*w) for w in WALLS]
    parts.append(f"""    <body name="table" pos="{tx:g} {ty:g} 0">
      <geom type="box" pos="0 0 {th - 0.02:g}" size="{thx:g} {thy:g} 0.02" rgba="0.55 0.4 0.25 1"
            contype="2" conaffinity="1"/>
      <geom type="box" pos="0 0 {(th - 0.04) / 2:g}" size="0.05 0.05 {(th - 0.04) / 2:g}"
            rgba="0.45 0.3 0.2 1" contype="2" conaffinity="1"/>
    </body>""")
    for k, (size, mass) in enumerate(((0.02, 0.1), (0.03, 0.2), (0.04, 0.4))):
        x = tx - 0.2 + 0.2 * k
        parts.append(f"""    <body name="object_{k}" pos="{x:g} {ty:g} {th + size:g}">
      <freejoint/>
      <geom type="box" size="{size:g} {size:g} {size:g}" mass="{mass:g}" rgba="0.2 0.5 0.8 1"
            contype="2" conaffinity="3" friction="1 0.02 0.001"/>
    </body>""")
    dx, dy = DOCK
    parts.append(f"""    <body name="charging_dock" pos="{dx:g} {dy:g} 0">
      <geom name="dock" type="box" pos="0 0 0.2" size="0.1 0.25 0.2" rgba="0.2 0.2 0.25 1"
            contype="2" conaffinity="1"/>
      <site name="charging_contacts" pos="0.11 0 0.1" size="0.02"/>
    </body>
    <geom name="shelf" type="box" pos="4.5 -2.2 0.9" size="0.25 0.6 0.9"
          rgba="0.6 0.6 0.65 1" contype="2" conaffinity="1"/>""")
    if name == "grasp":
        (bx, by, bz), half, mass = GRASP_BOX
        parts.append(f"""    <geom name="stand" type="box" pos="{bx:g} {by:g} {(bz - half) / 2:g}"
          size="0.012 0.012 {(bz - half) / 2:g}" rgba="0.5 0.5 0.5 1" contype="2"
          conaffinity="1"/>
    <body name="grasp_box" pos="{bx:g} {by:g} {bz:g}">
      <freejoint/>
      <geom type="box" size="{half:g} {half:g} {half:g}" mass="{mass:g}"
            rgba="0.9 0.4 0.1 1" contype="2" conaffinity="3" friction="1.5 0.02 0.002"/>
    </body>""")
    parts += _obstacles(name)
    return "\n".join(parts)
