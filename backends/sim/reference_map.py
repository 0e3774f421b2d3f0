"""The reference map of a scene (ruling 15): its static world, rasterized.

Every world geom (group 0) fixed to the world body whose vertical extent meets the band
the robot occupies, from BAND_LOW above the floor to the robot's height at home
(:func:`robot_height`, from its MuJoCo model: 1.73 m, the head's top), is drawn as its
footprint: walls, furniture legs, the shelf, the dock, and what overhangs the floor
below the robot's height, the table top (0.71-0.75 m) over its leg; not the floor, not
what is above the robot, not movable objects (bodies on a joint). The lidars scan at
0.3 m and see only the leg, but the thighs and shanks above the base would hit the top:
with its footprint in the map the planner keeps the robot's outline clear of it, and a
goal under it or too close to it for the base is refused at once (issue 24). Cells a
footprint covers in part are occupied (so a face lies inside its cells, as the returns
of a mapped wall do), every other cell of the room's bounding box free, a margin around
it unknown. The map frame is the world's.

Localization is not misled by a footprint the lidars do not see: its likelihood field
scores where beams end, and a beam ending on the leg ends inside the top's footprint
(distance 0) as it ended on the leg's.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Final

import mujoco
import numpy as np
from skimage.draw import polygon

from backends.navstack.map_store import FREE, OCCUPIED, UNKNOWN, GridMap

BAND_LOW: Final = 0.02
MARGIN: Final = 0.5  # m of unknown around the world's footprints


@lru_cache(maxsize=1)
def robot_height() -> float:
    """The top of the robot at home above the floor (m): the highest point of its geoms
    (group 1) in its MuJoCo model, the base on the floor."""
    from gateway.robot import HOME
    from gateway.robot.mjcf import mjcf

    model = mujoco.MjModel.from_xml_string(mjcf())
    data = mujoco.MjData(model)
    for name, q in HOME.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = q
    mujoco.mj_forward(model, data)
    tops = [
        float(pts[:, 2].max())
        for g in range(model.ngeom)
        if model.geom_group[g] == 1 and (pts := _hull(model, data, g)) is not None
    ]
    if not tops:
        raise ValueError("the robot's model has no geoms in group 1")
    return max(tops)


def _hull(
    model: mujoco.MjModel, data: mujoco.MjData, g: int, grow: float = 0.0
) -> np.ndarray | None:
    """Points (K, 3) in the world whose convex hull holds geom ``g`` (grown by ``grow``
    sideways); None for planes and meshes."""
    # an int: a numpy int32 is never ``in`` a tuple of mjtGeom values (the enum's ``==``
    # does not take it), which dropped every cylinder and capsule
    t = int(model.geom_type[g])
    size = model.geom_size[g]
    pos, R = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
    if t == int(mujoco.mjtGeom.mjGEOM_BOX):
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        grown = size + np.array([grow, grow, 0.0])
        pts = pos + (corners * grown) @ R.T
    elif t in (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE)):
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        rad = size[0] + grow
        ring = np.stack([np.cos(a) * rad, np.sin(a) * rad, np.zeros_like(a)], 1)
        half = size[1] + (size[0] if t == int(mujoco.mjtGeom.mjGEOM_CAPSULE) else 0.0)
        up = np.array([0.0, 0.0, half])
        pts = np.concatenate([ring - up, ring + up]) @ R.T + pos
    elif t == int(mujoco.mjtGeom.mjGEOM_SPHERE):
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        pts = pos + np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], 1) * (size[0] + grow)
        up = np.array([0.0, 0.0, size[0]])
        pts = np.concatenate([pts - up, pts + up])
    else:
        return None  # planes (the floor), meshes: none in the scenes
    return np.asarray(pts)


def _static_geoms(
    model: mujoco.MjModel, data: mujoco.MjData, grow: float = 0.0
) -> list[np.ndarray]:
    """Footprint polygons (K, 2) of the static world geoms in the robot's band."""
    out = []
    top = robot_height()
    for g in range(model.ngeom):
        if model.geom_group[g] != 0 or model.body_weldid[model.geom_bodyid[g]] != 0:
            continue
        pts = _hull(model, data, g, grow)
        if pts is None or pts[:, 2].max() < BAND_LOW or pts[:, 2].min() > top:
            continue
        xy = pts[:, :2]
        c = xy.mean(axis=0)
        order = np.argsort(np.arctan2(xy[:, 1] - c[1], xy[:, 0] - c[0]))
        out.append(xy[order])
    return out


def scene_model(scene: str) -> mujoco.MjModel:
    """The world of ``scene`` alone, without the robot."""
    from .world import scene as world_xml

    return mujoco.MjModel.from_xml_string(
        f"<mujoco><worldbody>{world_xml(scene)}</worldbody></mujoco>"
    )


def reference_map(model: mujoco.MjModel, resolution: float = 0.05) -> GridMap:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # grown by just under half a cell: a cell is occupied where the world covers any of
    # it, so a wall's face lies in its occupied cells as a mapped wall's returns do
    polys = _static_geoms(model, data, grow=0.499 * resolution)
    if not polys:
        raise ValueError("the scene has no static geoms to map")
    allp = np.concatenate(polys)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    origin = np.floor((lo - MARGIN) / resolution) * resolution
    w, h = (np.ceil((hi + MARGIN - origin) / resolution)).astype(int)
    cells = np.full((h, w), UNKNOWN, np.int8)
    r0, c0 = np.floor((lo - origin) / resolution).astype(int)[::-1]
    r1, c1 = np.ceil((hi - origin) / resolution).astype(int)[::-1]
    cells[r0:r1, c0:c1] = FREE
    for p in polys:
        uv = (p - origin) / resolution - 0.5  # cell centres inside the footprint
        rr, cc = polygon(uv[:, 1], uv[:, 0], shape=cells.shape)
        cells[rr, cc] = OCCUPIED
        if len(rr):
            continue
        # a footprint thinner than a cell still marks the cells its corners are in
        rr2 = np.clip(np.floor((p[:, 1] - origin[1]) / resolution).astype(int), 0, h - 1)
        cc2 = np.clip(np.floor((p[:, 0] - origin[0]) / resolution).astype(int), 0, w - 1)
        cells[rr2, cc2] = OCCUPIED
    return GridMap(cells, resolution, (float(origin[0]), float(origin[1]), 0.0))
