"""Obstacles the reference map does not have: the ``obstacles`` scene and
``_sim/place_obstacle``, which places, moves or parks one while the robot drives; the
lidars see it."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import mujoco
import numpy as np
import pytest

from backends.sim import SimBackend
from backends.sim.reference_map import reference_map, scene_model
from backends.sim.world import OBSTACLES
from gateway.client import Robot
from gateway.transport import ServiceError
from gateway.transport.keys import key_of
from schemas import LaserScan
from schemas.protocol import SimReply

from .sim_helpers import sim_gateway

FRONT_LIDAR_X = 0.31  # m ahead of base_footprint (gateway/robot/mjcf.py)


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    yield from sim_gateway(tmp_path_factory.mktemp("obstacles"), speed=0)


def place(robot: Robot, **req: Any) -> SimReply:
    key = key_of("_sim/place_obstacle", robot.node.namespace)
    return robot.node.query(key, SimReply, req, 5.0)


def ahead(robot: Robot, b: SimBackend) -> float:
    """The front lidar's straight-ahead range in a scan taken after now."""
    t0 = b.robot.time
    scan = robot.next(
        "/laser_scan/front",
        timeout=10,
        where=lambda s: s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec > t0 + 0.01,
    )
    assert isinstance(scan, LaserScan)
    mid = len(scan.ranges) // 2
    return float(np.median(scan.ranges[mid - 2 : mid + 3]))


def test_a_placed_obstacle_is_seen_and_a_parked_one_is_gone(
    sim: tuple[SimBackend, Robot],
) -> None:
    b, robot = sim
    x, y, yaw = b.periphery.true_pose()
    clear = ahead(robot, b)
    assert clear > 4.0  # through the doorway to the front wall
    hx = OBSTACLES["box_2"][1][0]
    at = (x + 1.3 * math.cos(yaw), y + 1.3 * math.sin(yaw))
    r = place(robot, name="box_2", x=at[0], y=at[1], yaw=yaw)
    assert r.success and "box_2" in r.message
    assert ahead(robot, b) == pytest.approx(1.3 - hx - FRONT_LIDAR_X, abs=0.04)
    # moved further away while it stands: seen there
    r = place(robot, name="box_2", x=x + 2.0 * math.cos(yaw), y=y + 2.0 * math.sin(yaw))
    assert r.success
    assert ahead(robot, b) == pytest.approx(2.0 - hx - FRONT_LIDAR_X, abs=0.04)
    assert place(robot, name="box_2", park=True).success
    assert ahead(robot, b) == pytest.approx(clear, abs=0.05)


@pytest.mark.parametrize(
    ("req", "code", "field"),
    [
        ({"name": "anvil", "x": 1.0, "y": 0.0}, "unknown_name", "name"),
        ({"name": "a" * 100, "x": 1.0, "y": 0.0}, "too_long", "name"),
        ({"name": "box_0", "x": float("nan"), "y": 0.0}, "not_finite", "x"),
        ({"name": "box_0", "x": 4.9, "y": 0.0}, "out_of_range", "x"),
        ({"name": "box_0", "x": 1.0, "y": -3.5}, "out_of_range", "y"),
        ({"name": "box_0", "x": 0.3, "y": 0.0}, "not_allowed", "x"),  # onto the robot
    ],
)
def test_bad_placements_are_refused_and_move_nothing(
    sim: tuple[SimBackend, Robot], req: dict[str, Any], code: str, field: str
) -> None:
    b, robot = sim
    before = b.robot.data.mocap_pos.copy()
    with pytest.raises(ServiceError) as e:
        place(robot, **req)
    assert e.value.code == code and e.value.field == field
    assert np.array_equal(b.robot.data.mocap_pos, before)


def test_the_obstacles_scene_has_what_the_reference_map_does_not() -> None:
    room, obstacles = scene_model("room"), scene_model("obstacles")
    a, c = reference_map(room), reference_map(obstacles)
    assert np.array_equal(a.cells, c.cells) and a.origin == c.origin
    # a ray along the start pose's heading at the lidars' height meets box_0 at 1.4 m
    d = mujoco.MjData(obstacles)
    mujoco.mj_forward(obstacles, d)
    geom = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(
        obstacles, d, np.array([0.0, 0.1, 0.3]), np.array([1.0, 0.0, 0.0]), None, 1, -1, geom
    )
    assert obstacles.geom(int(geom[0])).name == "box_0"
    assert dist == pytest.approx(1.6 - OBSTACLES["box_0"][1][0], abs=1e-6)
