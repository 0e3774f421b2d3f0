"""The dock in the front lidar's scan, from real MuJoCo ray casts of the room: found
where it is, from square on and from the side, and not where it is not."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from backends.navstack.dock_finder import find_dock
from backends.navstack.scan import MOUNTS
from backends.sim import sensors, world
from backends.sim.robot import MujocoRobot
from gateway.robot import HOME, mjcf

FACE = (world.DOCK[0] + world.DOCK_HALF[0], world.DOCK[1])


@pytest.fixture(scope="module")
def rig() -> tuple[MujocoRobot, sensors.Lidar]:
    robot = MujocoRobot(mjcf(world=world.scene("room"), floating=True), HOME)
    return robot, sensors.Lidar(robot.model, robot.data, "laser_forward_link")


def scan_from(rig: tuple[MujocoRobot, sensors.Lidar], x: float, y: float, yaw: float) -> np.ndarray:
    robot, lidar = rig
    m, d = robot.model, robot.data
    a = m.jnt_qposadr[m.joint("base").id]
    d.qpos[a : a + 3] = [x, y, 0.0]
    d.qpos[a + 3 : a + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    mujoco.mj_forward(m, d)
    return lidar.scan()


@pytest.mark.parametrize(
    "pose",
    [
        (-1.6, -2.0, math.pi),
        (-1.5, -1.7, math.pi - 0.3),
        (-1.2, -2.4, math.pi + 0.2),
        (-2.0, -1.0, -2.17),
    ],
)
def test_the_dock_is_found_where_it_is(
    rig: tuple[MujocoRobot, sensors.Lidar], pose: tuple[float, float, float]
) -> None:
    x, y, yaw = pose
    r = scan_from(rig, x, y, yaw)
    angles = rig[1].angles
    dock = find_dock(r, angles, MOUNTS["laser_forward_link"])
    assert dock is not None
    c, s = math.cos(yaw), math.sin(yaw)
    fx, fy = FACE[0] - x, FACE[1] - y
    want = (c * fx + s * fy, -s * fx + c * fy)  # the face's centre in base_footprint
    assert math.dist(dock.centre, want) < 0.015
    # its normal is the world's +x, seen from the base
    assert dock.normal[0] == pytest.approx(math.cos(-yaw), abs=0.05)
    assert dock.normal[1] == pytest.approx(math.sin(-yaw), abs=0.05)
    assert dock.width == pytest.approx(0.5, abs=0.03)


def test_no_dock_where_there_is_none(rig: tuple[MujocoRobot, sensors.Lidar]) -> None:
    # facing the doorway from the start pose, and facing the back wall beside the dock
    for pose in ((0.0, 0.0, 0.0), (-1.8, 1.5, math.pi)):
        r = scan_from(rig, *pose)
        assert find_dock(r, rig[1].angles, MOUNTS["laser_forward_link"]) is None
