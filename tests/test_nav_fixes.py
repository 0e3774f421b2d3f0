"""Smaller navigation defects, each checked as a user meets it: a set_map_name during a
mapping run names the next map, not the one being built (ruling 13); a goal that a
protective stop ends says so, not that a command the client never sent was refused;
a relative motion that starts before both lidars have been heard waits for them instead
of failing "the lidar scans stopped"."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from backends.navstack.base_driver import BaseDriver
from backends.navstack.map_store import MapStore
from backends.navstack.relative_motion import MotionParams, steps_to
from backends.sim import SimBackend
from gateway.client import Robot
from gateway.provider import Provider
from gateway.transport.keys import key_of
from schemas import (
    Header,
    LaserScan,
    NavigationStatus,
    Odometry,
    Point,
    Pose,
    PoseWithCovariance,
    Quaternion,
    Time,
    Twist,
)
from schemas.protocol import SimReply

from .sim_helpers import sim_gateway, sim_until, sim_wait


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot, Path]]:
    state = tmp_path_factory.mktemp("state")
    for b, robot in sim_gateway(state, speed=0.0, navigation=True):
        yield b, robot, state


def switch(robot: Robot, mode: int) -> None:
    goal = robot.action(
        "/supervisor/change_system_mode", {"target_mode": {"mode": mode}}, timeout=60
    )
    assert goal.result.success, goal.result.message


@pytest.mark.slow
def test_set_map_name_while_mapping_names_the_next_map(sim: tuple[Any, Robot, Path]) -> None:
    b, robot, state = sim
    switch(robot, 3)  # MAPPING
    try:
        assert robot.call("/mapping_node/set_map_name", {"map_name": "first"}).success
        assert robot.call("/mapping_node/start_mapping").success
        sim_wait(b, 1.0)  # a few scans into the map
        r = robot.call("/mapping_node/set_map_name", {"map_name": "second"})
        assert r.success and "'first'" in r.message, r.message
        r = robot.call("/mapping_node/set_map_name", {"map_name": "first"})
        assert not r.success and "being built" in r.message
        r = robot.call("/mapping_node/finish_mapping", timeout=120)
        assert r.success and "'first'" in r.message, r.message
        store = MapStore(state / "maps", tidy=False)
        assert "first" in store.names() and "second" not in store.names()
        # the name set during the run is the next run's
        assert robot.call("/mapping_node/start_mapping").success
        sim_wait(b, 1.0)
        r = robot.call("/mapping_node/finish_mapping", timeout=120)
        assert r.success and "'second'" in r.message, r.message
        assert {"first", "second"} <= set(store.names())
        r = robot.call("/mapping_node/start_mapping")  # each name makes one map
        assert not r.success and "set_map_name" in r.message
    finally:
        switch(robot, 1)  # AUTONOMOUS


@pytest.mark.slow
def test_a_goal_ended_by_a_protective_stop_says_so(sim: tuple[Any, Robot, Path]) -> None:
    b, robot, _ = sim
    seen: list[NavigationStatus] = []
    sub = robot.subscribe("_gateway/navigation", seen.append)
    try:
        nav = robot.base.navigate_to(1.2, -0.6, 0.0)
        assert sim_until(b, lambda: nav.state == "driving", seconds=20)
        key = key_of("_sim/motor_dropout", robot.node.namespace)
        r = robot.node.query(key, SimReply, {"joint": "LEFT_J4", "seconds": 2.0}, 5.0)
        assert r.success, r.message
        assert nav.wait(60)
        s = nav.status
        assert s is not None and s.state == "failed", s
        assert "cmd_vel" not in s.reason, s.reason  # the client sent none
        assert "the base stopped" in s.reason and "EtherCAT" in s.reason, s.reason
        sim_wait(b, 2.5)  # the motor is back by itself
    finally:
        sub.close()
        robot.publish("/control/cmd_vel", {})


class _Base(Provider):
    """A base that takes the driver's twists (the odometry below integrates them)."""

    provides = frozenset({"/control/cmd_vel"})

    def __init__(self) -> None:
        self.twist = (0.0, 0.0)

    def on_command(self, name: str, msg: Any) -> None:
        self.twist = (msg.linear.x, msg.angular.z)


class _Taps:
    def __init__(self) -> None:
        self.fns: dict[str, Any] = {}

    def tap(self, name: str, fn: Any) -> None:
        self.fns[name] = fn


def _scan(t: float, frame: str) -> LaserScan:
    return LaserScan(
        header=Header(stamp=Time.from_seconds(t), frame_id=frame),
        angle_min=-1.0,
        angle_max=1.0,
        angle_increment=0.5,
        range_min=0.1,
        range_max=10.0,
        ranges=[9.0] * 5,  # nothing near
    )


def test_a_motion_right_after_start_up_waits_for_the_lidars() -> None:
    """The first ctrl_pose after start-up once failed "the lidar scans stopped" while the
    lidars published: the odometry comes at 50 Hz from the first 20 ms, the lidars at
    10 Hz (the rear half a period after the front), so a goal in that first 0.1 s found
    no rear scan yet. The driver's own clock is the odometry's stamps, as on the robot."""
    base, taps = _Base(), _Taps()
    driver = BaseDriver(base)
    driver.start(taps)  # type: ignore[arg-type]
    stop = threading.Event()
    x = [0.0]

    def robot() -> None:  # 50 Hz odometry, scans from 0.3 s of robot time on
        t = 0.0
        while not stop.is_set():
            t += 0.02
            x[0] += base.twist[0] * 0.02
            taps.fns["/feedback/odom"](
                Odometry(
                    header=Header(stamp=Time.from_seconds(t), frame_id="odom"),
                    pose=PoseWithCovariance(
                        pose=Pose(position=Point(x=x[0]), orientation=Quaternion(w=1.0))
                    ),
                    twist=_twist(base.twist[0]),
                )
            )
            if t > 0.3 and round(t / 0.02) % 5 == 0:
                taps.fns["/laser_scan/front"](_scan(t, "laser_forward_link"))
                taps.fns["/laser_scan/rear"](_scan(t, "laser_back_link"))
            time.sleep(0.002)

    threading.Thread(target=robot, daemon=True).start()
    try:
        deadline = time.monotonic() + 10
        while driver.odometry() is None and time.monotonic() < deadline:
            time.sleep(0.001)
        params = MotionParams()
        steps = steps_to((0.0, 0.0, 0.0), (0.3, 0.0, 0.0), params)
        out = driver.run(steps, threading.Event(), params, guard=True)
        assert out.ok, out.reason
        assert math.isclose(x[0], 0.3, abs_tol=0.05)
        # scans that do stop still end the motion, naming the lidar
        got = driver.odometry()
        assert got is not None
        assert "front lidar's scans stopped" in driver.scans_missing(got[0] + 1.0)
    finally:
        stop.set()


def _twist(vx: float) -> Any:
    from schemas import TwistWithCovariance, Vector3

    return TwistWithCovariance(twist=Twist(linear=Vector3(x=vx)))
