"""The depth cameras' voxel layer (backends/navstack/voxel_layer.py) on frames MuJoCo
ray-casts from the front depth camera of the robot standing in the room: the real
model, the camera's mount and intrinsics as the renderer has them, the world's geoms
(group 0) only, as the camera would see them (the robot's own are group 1)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from backends.navstack.costmap import Costmap
from backends.navstack.voxel_layer import VoxelLayer, VoxelParams, depth_rays
from backends.sim import world
from backends.sim.cameras.calibration import Intrinsics
from backends.sim.reference_map import reference_map, scene_model
from gateway.robot.cameras import OPTICAL_TO_MUJOCO, RIG
from gateway.robot.mjcf import mjcf

FRONT = next(c for c in RIG if c.name == "orbbec_front")
#: the layer's rays: the 640 x 480 image seen at 64 x 48 (what 5 cm cells need)
W, H = 64, 48
#: a box the map does not have, beside the way to the table
BOX_XML = '<geom type="box" pos="0.9 0.9 0.3" size="0.15 0.15 0.3"/>'


def robot_in(extra: str = "") -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(mjcf(world=world.scene("room") + extra, floating=True))
    return model, mujoco.MjData(model)


def frame(
    model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float, yaw: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The front depth camera's frame with the base at (x, y, yaw): its optical centre
    in the world and the points (N, 3) of its rays, and which rays hit."""
    j = model.jnt_qposadr[0]
    data.qpos[j : j + 3] = (x, y, 0.0)
    data.qpos[j + 3 : j + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    mujoco.mj_forward(model, data)
    cam = model.camera(FRONT.name).id
    o = data.cam_xpos[cam].copy()
    r_opt = data.cam_xmat[cam].reshape(3, 3) @ OPTICAL_TO_MUJOCO  # optical axes in world
    k = Intrinsics.of(FRONT, W, H)
    v, u = np.mgrid[0:H, 0:W]
    d_opt = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones((H, W))], -1).reshape(-1, 3)
    d_world = d_opt @ r_opt.T
    unit = d_world / np.linalg.norm(d_world, axis=1)[:, None]
    dist = np.zeros(len(unit))
    geom = np.zeros(len(unit), np.int32)
    groups = np.array([1, 0, 0, 0, 0, 0], np.uint8)  # the world's geoms
    mujoco.mj_multiRay(
        model, data, o, unit.ravel(), groups, 1, -1, geom, dist, None, len(unit), 12.0
    )
    lo, hi = FRONT.depth or (0.15, 10.0)
    depth = np.where(dist > 0, dist / np.linalg.norm(d_world, axis=1), 0.0)  # along the axis
    depth[(depth < lo) | (depth > hi)] = 0.0  # as the camera's 16UC1: no return
    pts, hit = depth_rays(depth.reshape(H, W), k.fx, k.fy, k.cx, k.cy, stride=1)
    return o, pts @ r_opt.T + o, hit


def cells(cm: Costmap, x0: float, x1: float, y0: float, y1: float) -> tuple[slice, slice]:
    """The costmap's cells (rows, cols) from (x0, y0) to (x1, y1), both included."""
    c0, c1 = (int(v) for v in (np.array([x0, x1]) - cm.origin[0]) // cm.resolution)
    r0, r1 = (int(v) for v in (np.array([y0, y1]) - cm.origin[1]) // cm.resolution)
    return slice(r0, r1 + 1), slice(c0, c1 + 1)


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="z_voxels"):
        VoxelParams(z_voxels=0)
    with pytest.raises(ValueError, match="min_obstacle_height"):
        VoxelParams(min_obstacle_height=2.0)
    with pytest.raises(ValueError, match="obstacle_max_range"):
        VoxelParams(obstacle_max_range=5.0, raytrace_max_range=4.0)


def test_the_table_top_seen_from_afar_stays_marked_when_rays_pass_under_it() -> None:
    """From 2.4 m the camera sees the top's edge (0.71-0.75 m: its view reaches 14 deg
    above level); 1 m closer the top is out of view and the rays to the floor beyond
    pass under it: in 3D they do not clear it (a 2D layer's would). The floor marks
    nothing."""
    model, data = robot_in()
    layer = VoxelLayer((160, 200), 0.05, (-4.0, -4.0))

    def i(v: float) -> int:  # a coordinate's row or column
        return int((v + 4.0) // 0.05)

    layer.integrate(*frame(model, data, -1.0, 1.6, 0.0))
    top = layer.voxels[7]  # the 0.7-0.8 m level
    edge = top[i(1.2) : i(2.0), i(1.35) : i(1.5)].any(axis=1)
    assert edge.mean() > 0.8, "the top's -x edge, seen from 2.4 m"
    seen = layer.marked()[i(1.0) : i(2.2), i(1.35) : i(2.2)].copy()
    assert not layer.marked()[i(1.2) : i(2.0), i(-0.5) : i(1.3)].any(), "the floor"
    layer.integrate(*frame(model, data, 0.0, 1.6, 0.0))
    # (a ray ending on the top's underside may clear a voxel it crosses just below it,
    # in the 0.7-0.71 m of a 0.1 m voxel that is free: a voxel or two of the 100)
    edge = layer.voxels[7][i(1.2) : i(2.0), i(1.35) : i(1.5)].any(axis=1)
    assert edge.mean() > 0.8, "rays passing under the top do not clear it"
    kept = layer.marked()[i(1.0) : i(2.2), i(1.35) : i(2.2)] & seen
    assert kept.sum() >= 0.95 * seen.sum() > 50, (kept.sum(), seen.sum())


def test_a_box_is_marked_then_cleared_when_it_is_gone_and_the_costmap_has_it() -> None:
    """A box the map does not have: the costmap's obstacle layer gets it from the depth
    frame (lethal around it); once it is gone the next frame's rays pass where it
    stood and clear it."""
    cm = Costmap(reference_map(scene_model("room")))
    model, data = robot_in(BOX_XML)
    assert cm.integrate_depth(*frame(model, data, -0.5, 0.9, 0.0))
    box = cells(cm, 0.78, 0.78, 0.8, 1.0)  # its -x face, the one the camera sees
    assert cm.obstacles[box].any() and cm.lethal[box].all()
    assert cm.lethal[cells(cm, 0.5, 0.5, 0.9, 0.9)].all(), "0.28 m from its face"
    model, data = robot_in()
    assert cm.integrate_depth(*frame(model, data, -0.5, 0.9, 0.0))
    assert not cm.obstacles[cells(cm, 0.7, 1.1, 0.7, 1.1)].any()
    assert not cm.lethal[cells(cm, 0.5, 0.5, 0.9, 0.9)].any()
