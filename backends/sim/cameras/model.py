"""The cameras in MuJoCo: their MJCF, and the renderer's copy of the robot's model.

Each camera of the rig is a MuJoCo ``<camera>`` on its parent body, its frame MuJoCo's
(x right, y up, looking along -z), its ``fovy`` the rig's. :func:`sensor_model` compiles
the simulation's MJCF with every rig camera it lacks added to its parent body, and with
the settings that sensor images need: no multisampling (4x MSAA made software
rendering four times slower for edges nobody asked for), a coarser grid on planes,
coarser round shapes (16 x 8 facets instead of 28 x 16), an
offscreen buffer as large as the largest camera, and clipping planes in metres that
keep the nearest depth (0.01 m) and the farthest wall in view.
"""

from __future__ import annotations

from typing import Final

import mujoco
import numpy as np

from gateway.robot.cameras import Rig, camera_pose

ZNEAR: Final = 0.01  # m: nearer than any depth sensor's minimum range
ZFAR: Final = 100.0  # m: beyond the farthest wall
PLANE_GRID: Final = 1.0  # m between the grid lines MuJoCo draws a plane with
#: MuJoCo's tessellation of spheres, capsules and cylinders (its default: 28 x 16)
SLICES: Final = 16
STACKS: Final = 8


def add_cameras(spec: mujoco.MjSpec, rig: Rig) -> None:
    """Add to ``spec`` every camera of ``rig`` it does not have yet."""
    for cam in rig.cameras:
        if spec.camera(cam.name) is not None:
            continue
        body = spec.body(cam.parent)
        if body is None:
            raise ValueError(f"camera {cam.name}: the model has no body {cam.parent!r}")
        pos, quat = camera_pose(cam)
        body.add_camera(name=cam.name, pos=pos.tolist(), quat=list(quat), fovy=cam.fovy)


def sensor_model(xml: str, rig: Rig) -> mujoco.MjModel:
    """The model the renderer draws: the simulation's, with the rig's cameras."""
    spec = mujoco.MjSpec.from_string(xml)
    add_cameras(spec, rig)
    model = spec.compile()
    configure(model, rig)
    return model


def configure(model: mujoco.MjModel, rig: Rig) -> None:
    """Rendering settings for sensor images (on the renderer's own copy of the model)."""
    for cam in rig.cameras:
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam.name)
        if cid < 0:
            raise ValueError(f"the model has no camera {cam.name!r}")
        if abs(float(model.cam_fovy[cid]) - cam.fovy) > 1e-6:
            raise ValueError(
                f"camera {cam.name}: the model's fovy {model.cam_fovy[cid]} is not the rig's "
                f"{cam.fovy}"
            )
    model.vis.quality.offsamples = 0
    # MuJoCo draws a plane as a grid of quads, lit per vertex; the floor's 0.1 m grid is
    # 40 000 quads that cost software rendering 20 ms a frame, a 1 m grid 1 600
    planes = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    model.geom_size[planes, 2] = np.maximum(model.geom_size[planes, 2], PLANE_GRID)
    # The arms are 37 capsules: at 28 x 16 facets each, their vertices cost software GL
    # a third of an eye's frame (640x480: 16.8 ms of CPU, 11.7 at 16 x 8; bench/cameras.py
    # --only facets). A 16-gon is within 2 % of the radius: under a pixel at arm's length.
    model.vis.quality.numslices = min(int(model.vis.quality.numslices), SLICES)
    model.vis.quality.numstacks = min(int(model.vis.quality.numstacks), STACKS)
    model.vis.global_.offwidth = max(c.width for c in rig.cameras)
    model.vis.global_.offheight = max(c.height for c in rig.cameras)
    extent = float(model.stat.extent)
    model.vis.map.znear = ZNEAR / extent
    model.vis.map.zfar = ZFAR / extent
