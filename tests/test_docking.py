"""/control/ctrl_pose, /save_charging_pose and /auto_charing end to end, through a real
gateway on Zenoh and the real physics: relative goals are exact by odometry and stop
short of an obstacle, the charging pose is saved only 0.7-1.0 m from the dock, auto
charging backs the robot onto the dock until the contacts touch, a cancel stops the
base at once, and bad input or the wrong mode changes nothing. One gateway for the
module: the tests run in order (the robot drives from the start pose to the dock)."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from backends.navstack.charging_pose import ChargingPoses
from backends.navstack.map_store import MapStore
from backends.navstack.se2 import relative, wrap
from backends.sim import SimBackend
from backends.sim.world import DOCK, DOCK_HALF, OBSTACLES
from gateway.client import Robot
from gateway.robot.description import LIDARS
from gateway.transport import GoalRejected, ServiceError
from gateway.transport.keys import key_of
from schemas import GatewayInfo, NavigationStatus
from schemas.protocol import SimReply

from .sim_helpers import NavWatch, sim_gateway, sim_until, sim_wait

#: goals driven in the robot's time on an unpaced simulator: 30-80 s of wall time on two
#: quiet cores, 2-3 times that beside two CPU hogs (the suite's loaded runs)
pytestmark = pytest.mark.timeout(600)

DOCK_FACE_X = DOCK[0] + DOCK_HALF[0]
HALF_LENGTH = 0.3  # the base's front and back faces from its centre


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot, NavWatch]]:
    gen = sim_gateway(tmp_path_factory.mktemp("dock"), speed=0.0, navigation=True)
    b, robot = next(gen)
    watch = NavWatch(robot)
    try:
        assert sim_until(b, lambda: bool(watch.truth) and b.robot.time > 1.0, 10.0)
        yield b, robot, watch
        watch.close()
        assert not [e for e in watch.events if e.code == "protective_stop"], "a protective stop"
    finally:
        gen.close()


def pose_msg(x: float, y: float, yaw: float, sec: int, frame: str) -> dict[str, Any]:
    return {
        "header": {"frame_id": frame, "stamp": {"sec": sec}},
        "pose": {
            "position": {"x": x, "y": y},
            "orientation": {"z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
        },
    }


def ended(w: NavWatch, sec: int, timeout: float = 90.0) -> NavigationStatus:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        s = w.by_stamp(sec)
        if s and s[-1].state in ("reached", "failed", "canceled"):
            return s[-1]
        time.sleep(0.01)
    raise AssertionError(f"goal {sec} did not end: {[x.state for x in w.by_stamp(sec)]}")


def ctrl_pose(
    robot: Robot, w: NavWatch, x: float, y: float, yaw: float, sec: int
) -> NavigationStatus:
    robot.publish("/control/ctrl_pose", pose_msg(x, y, yaw, sec, "base_footprint"))
    return ended(w, sec)


def raw_put(robot: Robot, name: str, obj: Any) -> None:
    robot.node.session.put(
        robot.node.key(name), json.dumps(obj).encode(), encoding=zenoh.Encoding("application/json")
    )


def truth(b: SimBackend) -> tuple[float, float, float]:
    return b.periphery.true_pose()


def odom(b: SimBackend) -> tuple[float, float, float]:
    x, y, yaw = b.periphery.base.odom
    return float(x), float(y), float(yaw)


def test_bad_relative_goals_are_refused_and_the_base_stays(
    sim: tuple[SimBackend, Robot, NavWatch],
) -> None:
    b, robot, w = sim
    before = truth(b)
    # sent as raw JSON (the client would refuse them itself, by the same schema)
    raw_put(robot, "/control/ctrl_pose", pose_msg(0.5, 0.0, 0.0, 900, "map"))
    e = w.event("ctrl_pose", "bad_value")
    assert e.field == "header.frame_id" and "base_footprint" in e.message
    bad = pose_msg(0.5, 0.0, 0.0, 901, "")
    bad["pose"]["orientation"] = {"z": 0.5, "w": 0.5}
    raw_put(robot, "/control/ctrl_pose", bad)
    e = w.event("ctrl_pose", "not_unit_quaternion")
    assert e.field.startswith("pose.orientation")
    # no charging pose saved yet: auto charging is refused, naming what it lacks
    with pytest.raises(GoalRejected) as rej:
        robot.send_goal("/auto_charing", {"force": False})
    assert rej.value.field == "charging_pose" and "/save_charging_pose" in rej.value.message
    # the dock is behind the robot at the start pose: nothing is saved
    r = robot.call("/save_charging_pose", {})
    assert not r.success and "no dock in the front scan" in r.message
    sim_wait(b, 0.3)
    after = truth(b)
    assert math.dist(before[:2], after[:2]) < 0.002 and abs(wrap(after[2] - before[2])) < 0.005
    assert not w.by_stamp(900) and not w.by_stamp(901)


def test_ctrl_pose_is_exact_by_odometry(sim: tuple[SimBackend, Robot, NavWatch]) -> None:
    b, robot, w = sim
    start = odom(b)
    goal = (0.4, 0.2, math.radians(45.0))
    s = ctrl_pose(robot, w, *goal, sec=1)
    assert s.state == "reached" and s.source == "ctrl_pose", s.reason
    assert s.goal.header.frame_id == "base_footprint"
    sim_wait(b, 0.3)  # at rest
    moved = relative(start, odom(b))
    err = relative(goal, moved)
    assert math.hypot(err[0], err[1]) < 0.02, moved
    assert abs(math.degrees(wrap(err[2]))) < 1.0, moved
    states = [x.state for x in w.by_stamp(1)]
    assert states[0] == "driving" and states[-1] == "reached"


def place(robot: Robot, **req: Any) -> SimReply:
    key = key_of("_sim/place_obstacle", robot.node.namespace)
    return robot.node.query(key, SimReply, req, 5.0)


def test_ctrl_pose_stops_short_of_an_obstacle(sim: tuple[SimBackend, Robot, NavWatch]) -> None:
    b, robot, w = sim
    x, y, yaw = truth(b)
    hx = OBSTACLES["box_2"][1][0]
    ahead = 1.1  # m from the base's centre to the box's centre
    assert place(
        robot, name="box_2", x=x + ahead * math.cos(yaw), y=y + ahead * math.sin(yaw), yaw=yaw
    ).success
    try:
        s = ctrl_pose(robot, w, 1.5, 0.0, 0.0, sec=2)
        assert s.state == "failed" and "obstacle" in s.reason, s.reason
        sim_wait(b, 0.5)
        x1, y1, _ = truth(b)
        gap = ahead - math.hypot(x1 - x, y1 - y) - hx - HALF_LENGTH
        assert 0.2 <= gap <= 0.33, gap  # the base came to rest about 0.25 m from the box
    finally:
        assert place(robot, name="box_2", park=True).success


def test_a_client_cmd_vel_cancels_ctrl_pose(sim: tuple[SimBackend, Robot, NavWatch]) -> None:
    b, robot, w = sim
    sim_wait(b, 0.3)  # scans without the box the last test parked
    robot.publish("/control/ctrl_pose", pose_msg(0.0, 0.0, math.radians(90.0), 6, ""))
    assert sim_until(b, lambda: any(s.state == "driving" for s in w.by_stamp(6)), 5.0)
    sim_wait(b, 0.3)
    robot.publish("/control/cmd_vel", {"linear": {"x": 0.0}, "angular": {"z": 0.0}})
    s = ended(w, 6, timeout=10)
    assert s.state == "canceled" and "cmd_vel" in s.reason, s.reason
    sim_wait(b, 0.6)  # the base brakes, then stays (the client's zero twist holds it)
    yaw = truth(b)[2]
    sim_wait(b, 0.5)
    assert abs(wrap(truth(b)[2] - yaw)) < 0.01


def switch(robot: Robot, mode: int) -> None:
    res = robot.action(
        "/supervisor/change_system_mode",
        {"target_mode": {"mode": mode}, "startup": False},
        timeout=30,
    ).result
    assert res.success, res.message


def test_outside_autonomous_nothing_runs(sim: tuple[SimBackend, Robot, NavWatch]) -> None:
    b, robot, w = sim
    switch(robot, 2)  # TELEOPERATION: localization only
    try:
        info = robot.node.query("_gateway/info", GatewayInfo)
        avail = {e.plain_name: e.available for e in info.endpoints}
        assert not avail["/control/ctrl_pose"] and not avail["/auto_charing"]
        before = truth(b)
        robot.publish("/control/ctrl_pose", pose_msg(0.3, 0.0, 0.0, 903, ""))
        e = w.event("ctrl_pose", "unavailable")
        assert "AUTONOMOUS" in e.message
        with pytest.raises(ServiceError) as err:
            robot.call("/save_charging_pose", {})
        assert err.value.code == "unavailable" and "AUTONOMOUS" in str(err.value)
        with pytest.raises(GoalRejected) as rej:
            robot.send_goal("/auto_charging", {"force": False})
        assert rej.value.code == "unavailable" and "AUTONOMOUS" in rej.value.message
        sim_wait(b, 0.3)
        assert math.dist(before[:2], truth(b)[:2]) < 0.002
    finally:
        switch(robot, 1)


def test_save_charging_pose_then_dock_and_cancel(sim: tuple[SimBackend, Robot, NavWatch]) -> None:
    b, robot, w = sim
    lidar_x = LIDARS["laser_forward_link"][0]  # the front lidar, ahead of the base's centre
    # 1.15 m from the dock's face to the front lidar: too far, refused with the distance
    robot.publish(
        "/control/nav2_pose", pose_msg(DOCK_FACE_X + 1.15 + lidar_x, DOCK[1], math.pi, 3, "map")
    )
    assert ended(w, 3).state == "reached"
    r = robot.call("/save_charging_pose", {})
    assert not r.success and "m in front of the robot" in r.message, r.message
    seen = float(r.message.split("the dock is ")[1].split(" m")[0])
    x, _, _ = truth(b)
    assert seen == pytest.approx(x - lidar_x - DOCK_FACE_X, abs=0.03)
    # 0.3 m closer: 0.85 m, saved, the pose in the reply
    assert ctrl_pose(robot, w, 0.3, 0.0, 0.0, sec=4).state == "reached"
    r = robot.call("/save_charging_pose", {})
    assert r.success and "saved the charging pose (" in r.message, r.message
    folder = map_folder(robot)
    assert (folder / "room.charging.json").exists()
    # from a start beside the charging pose: it docks, the contacts touch
    assert ctrl_pose(robot, w, -0.3, -0.3, -0.4, sec=5).state == "reached"
    t0 = b.robot.time
    res = robot.action("/auto_charing", {"force": False}, timeout=120)
    assert res.status == 4 and res.result.result, res.result.message
    assert b.charging.state(b.now()).charging

    def docked() -> list[str]:
        with w.lock:
            return [s.state for s in w.status if s.source == "auto_charing"]

    assert sim_until(b, lambda: docked()[-1:] == ["reached"], 2.0), docked()
    assert "docking" in docked()
    print(f"docked in {b.robot.time - t0:.1f} s of robot time")
    # on the dock, force = false: done at once, nothing moves
    at = truth(b)
    res = robot.action("/auto_charging", {"force": False}, timeout=30)
    assert res.result.result and "already" in res.result.message
    assert math.dist(at[:2], truth(b)[:2]) < 0.003
    # force = true drives off to dock again; a cancel stops the base at once
    goal = robot.send_goal("/auto_charing", {"force": True})
    assert sim_until(b, lambda: math.dist(at[:2], truth(b)[:2]) > 0.05, 10.0)
    goal.cancel()
    res = goal.result(timeout=30)
    assert res.status == 5 and not res.result.result
    t1 = b.robot.time
    assert sim_until(b, lambda: abs(b.periphery.base.odom_twist[0]) < 0.01, 0.5)
    assert b.robot.time - t1 < 0.5
    # the charging pose is on disk for the map, as the next start reads it
    cp = ChargingPoses(folder).load("room", MapStore(folder).load("room"))
    assert cp is not None and cp.map == "room" and r.message.count(f"{cp.pose[0]:.3f}") == 1


def map_folder(robot: Robot) -> Path:
    return Path(robot.call("/map_manager/get_map_folder", {}).data)


@pytest.mark.parametrize("goal", [(-1.0, 1.8, 0.0), (0.5, 0.5, 0.0)])
def test_from_the_dock_goals_that_turn_first_are_reached(
    sim: tuple[SimBackend, Robot, NavWatch], goal: tuple[float, float, float]
) -> None:
    """Docked (its back against the dock: no turn on the spot fits there), a goal behind
    or beside the dock, whose path turns first: the base drives straight out ahead until
    a whole turn fits, then on to the goal (it failed "blocked ... after 2 rounds of
    stop, back up and replan", issue 24)."""
    b, robot, _ = sim
    res = robot.action("/auto_charing", {"force": False}, timeout=120)
    assert res.status == 4 and res.result.result, res.result.message
    assert b.charging.state(b.now()).charging
    handle = robot.base.navigate_to(*goal)
    s = handle.result(timeout=600)
    assert s.state == "reached", s
    x, y, yaw = truth(b)
    # reached by localization within 4 cm; by the truth 7.4 cm in one full run of two
    # (the estimate after leaving the dock off by the rest): what is tested here is the
    # leaving, as the doorway goal's 0.1 m (the 4 cm are bench/navigation.py's)
    assert math.dist((x, y), goal[:2]) <= 0.1 and abs(wrap(yaw - goal[2])) <= 0.1
