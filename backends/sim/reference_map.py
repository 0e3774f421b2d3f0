"""The reference map of a scene (ruling 15): its static world, rasterized.

Every world geom (group 0) fixed to the world body whose vertical extent meets the band
the base occupies, [BAND_LOW, BAND_HIGH] m above the floor (the lidars scan at 0.3 m), is
drawn as its footprint: walls, furniture legs, the shelf, the dock; not the floor, not
what is above the base (a table top), not movable objects (bodies on a joint). Cells a
footprint covers in part are occupied (so a face lies inside its cells, as the returns
of a mapped wall do, and the map reads as one that mapping made), every other cell of
the room's bounding box free, a margin around it unknown. The map frame is the world's.
"""

from __future__ import annotations

from typing import Final

import mujoco
import numpy as np
from skimage.draw import polygon

from backends.navstack.map_store import FREE, OCCUPIED, UNKNOWN, GridMap

BAND_LOW: Final = 0.02
BAND_HIGH: Final = 0.45
MARGIN: Final = 0.5  # m of unknown around the world's footprints


def _static_geoms(
    model: mujoco.MjModel, data: mujoco.MjData, grow: float = 0.0
) -> list[np.ndarray]:
    """Footprint polygons (K, 2) of the static world geoms in the band."""
    out = []
    for g in range(model.ngeom):
        if model.geom_group[g] != 0 or model.body_weldid[model.geom_bodyid[g]] != 0:
            continue
        t = model.geom_type[g]
        size = model.geom_size[g]
        pos, R = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
        if t == mujoco.mjtGeom.mjGEOM_BOX:
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            grown = size + np.array([grow, grow, 0.0])
            pts = pos + (corners * grown) @ R.T
        elif t in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
            a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
            rad = size[0] + grow
            ring = np.stack([np.cos(a) * rad, np.sin(a) * rad, np.zeros_like(a)], 1)
            half = size[1] + (size[0] if t == mujoco.mjtGeom.mjGEOM_CAPSULE else 0.0)
            up = np.array([0.0, 0.0, half])
            pts = np.concatenate([ring - up, ring + up]) @ R.T + pos
        elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
            a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
            pts = pos + np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], 1) * (size[0] + grow)
            up = np.array([0.0, 0.0, size[0]])
            pts = np.concatenate([pts - up, pts + up])
        else:
            continue  # planes (the floor), meshes: none in the scenes
        if pts[:, 2].max() < BAND_LOW or pts[:, 2].min() > BAND_HIGH:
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
