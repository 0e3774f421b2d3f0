"""The simulated robot's navigation stack end to end, through a real gateway on Zenoh:
modes start and stop its nodes, mapping builds a map from the scans by driving,
localization on it follows the ground truth, and bad input changes nothing."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backends.navstack.distance_field import DistanceField
from backends.navstack.map_store import OCCUPIED, MapStore
from backends.navstack.se2 import Pose2, compose, relative, transform, wrap, yaw_of_quaternion
from backends.sim import SimBackend
from backends.sim.reference_map import reference_map, scene_model
from gateway.client import Robot, connect
from gateway.server import Gateway
from schemas import GatewayInfo, OccupancyGrid, PoseStamped, TFMessage

from .conftest import free_port, locator, wait_until
from .sim_helpers import sim_wait

#: a loop through both rooms and the doorway, clear of the table and the shelf
LOOP = [
    (2.2, 0.0),
    (3.8, 0.0),
    (4.0, 1.5),
    (3.8, 0.0),
    (2.2, 0.0),
    (1.0, -1.8),
    (-2.0, -1.2),
    (-2.0, 1.5),
    (0.3, 1.4),
    (0.0, 0.0),
]


def availability(robot: Robot) -> dict[str, bool]:
    """What ``_gateway/info`` says is available now (re-queried)."""
    info = robot.node.query("_gateway/info", GatewayInfo)
    return {e.plain_name: e.available for e in info.endpoints}


def planar(p: Any) -> Pose2:
    q = p.orientation
    return (p.position.x, p.position.y, yaw_of_quaternion(q.x, q.y, q.z, q.w))


class Poses:
    """chassis_pose and ground truth by stamp, both received over Zenoh."""

    def __init__(self, robot: Robot) -> None:
        self.est: dict[int, Pose2] = {}
        self.truth: dict[int, Pose2] = {}
        self.lock = threading.Lock()
        self.subs = [
            robot.node.subscribe("/feedback/chassis_pose", PoseStamped, self._on(self.est)),
            robot.node.subscribe("/_sim/ground_truth", PoseStamped, self._on(self.truth)),
        ]

    def _on(self, into: dict[int, Pose2]) -> Any:
        def on(m: PoseStamped) -> None:
            with self.lock:
                into[m.header.stamp.sec * 10**9 + m.header.stamp.nanosec] = planar(m.pose)

        return on

    def latest_truth(self) -> Pose2:
        with self.lock:
            return self.truth[max(self.truth)]

    def pairs(self, since_ns: int = 0) -> list[tuple[Pose2, Pose2]]:
        with self.lock:
            return [
                (self.est[k], self.truth[k])
                for k in sorted(self.est)
                if k in self.truth and k >= since_ns
            ]

    def clear(self) -> None:
        with self.lock:
            self.est.clear()
            self.truth.clear()


def drive_to(
    b: SimBackend, robot: Robot, poses: Poses, goal: tuple[float, float], speed: float = 0.4
) -> None:
    """Steer by the ground truth (the test's driver, not the robot's) through
    /control/cmd_vel: stop and turn towards the goal, then drive, commands ramped gently
    (0.3 m/s^2, 1 rad/s^2)."""
    deadline = b.robot.time + 60.0
    vx = wz = 0.0
    while b.robot.time < deadline:
        x, y, yaw = poses.latest_truth()
        dx, dy = goal[0] - x, goal[1] - y
        dist = math.hypot(dx, dy)
        if dist < 0.1:
            return
        err = wrap(math.atan2(dy, dx) - yaw)
        # turn in place, then drive with small corrections: turning while the modules
        # re-steer to translate shakes the torso enough to trip the collision check
        aligned = abs(err) < 0.15
        want_v = speed * min(1.0, dist / 0.4 + 0.2) if aligned else 0.0
        lim = 0.3 if vx > 0.05 else 0.6
        want_w = max(-lim, min(lim, 1.5 * err)) if aligned or vx < 0.02 else 0.0
        vx += max(-0.015, min(0.015, want_v - vx))
        wz += max(-0.05, min(0.05, want_w - wz))
        robot.publish("/control/cmd_vel", {"linear": {"x": vx}, "angular": {"z": wz}})
        sim_wait(b, 0.05)
    raise AssertionError(f"did not reach {goal}")


def stop(b: SimBackend, robot: Robot) -> None:
    robot.publish("/control/cmd_vel", {})  # the base's own ramp brings it to rest
    sim_wait(b, 1.5)


def switch(robot: Robot, mode: int) -> tuple[Any, list[str]]:
    fb: list[str] = []
    goal = robot.action(
        "/supervisor/change_system_mode",
        {"target_mode": {"mode": mode}},
        on_feedback=lambda f: fb.append(f.status),
        timeout=60,
    )
    return goal.result, fb


@pytest.fixture(scope="module")
def nav(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot, Path]]:
    state = tmp_path_factory.mktemp("state")
    port = free_port()
    b = SimBackend(speed=0.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=state)
    try:
        with connect(locator(port), timeout=30) as robot:
            yield b, robot, state
    finally:
        gw.close()


def test_first_start_is_localized_on_the_reference_map(nav: tuple[SimBackend, Robot, Path]) -> None:
    b, robot, state = nav
    st = robot.next("/supervisor/system_status", timeout=10)
    assert st.current_mode.mode_name == "AUTONOMOUS" and st.startup_mode.mode == 1
    assert robot.call("/map_manager/get_map_list").map_list == ["room"]
    assert robot.call("/map_manager/get_map_name").data == "room"
    info = robot.call("/map_manager/get_current_map_info")
    assert info.success and info.map_info.resolution == 0.05 and info.map_name == "room"
    assert info.map_path == str(state / "maps" / "room.yaml")
    assert robot.call("/map_manager/get_map_folder").data == str(state / "maps")
    av = availability(robot)
    assert av["/localization_node/relocalization"] and av["/map_manager/load_map"]
    assert av["/feedback/chassis_pose"] and not av["/mapping_node/start_mapping"]
    assert robot.node.query("_gateway/info", GatewayInfo).state_dir == str(state)
    poses = Poses(robot)
    m = robot.node.subscribe("/map", OccupancyGrid, lambda g: got.append(g))
    got: list[OccupancyGrid] = []
    tf: list[TFMessage] = []
    t = robot.node.subscribe("/tf", TFMessage, tf.append)
    sim_wait(b, 2.0)
    pairs = poses.pairs()
    assert len(pairs) > 40  # >= 20 Hz
    e, tr = pairs[-1]
    assert math.dist(e[:2], tr[:2]) < 0.05
    deadline = time.monotonic() + 10
    while not got and time.monotonic() < deadline:
        time.sleep(0.05)
    assert got and got[-1].info.width * got[-1].info.height == len(got[-1].data)
    # map -> odom rides in the frame tree's own messages on tf
    assert any(
        t.header.frame_id == "map" and t.child_frame_id == "odom"
        for m in tf[-5:]
        for t in m.transforms
    )
    for s in (*poses.subs, m, t):
        s.undeclare()


def test_bad_input_changes_nothing(nav: tuple[SimBackend, Robot, Path]) -> None:
    _, robot, state = nav
    files = sorted(p.name for p in (state / "maps").iterdir())
    # outside MAPPING, mapping_node is not running and says which mode runs it
    with pytest.raises(Exception, match="MAPPING"):
        robot.call("/mapping_node/start_mapping")
    with pytest.raises(Exception, match="map_name"):
        robot.call("/map_manager/load_map", {"map_name": "../etc"})
    r = robot.call("/map_manager/load_map", {"map_name": "nope"})
    assert not r.success and "no map named 'nope'" in r.message
    r = robot.call("/map_manager/remove_map", {"map_name": "room"})
    assert not r.success and "loaded for localization" in r.message
    r = robot.call("/map_manager/remove_map", {"map_name": "nope"})
    assert not r.success and "no map named" in r.message
    cov = [0.0] * 36
    for i in range(6):
        cov[7 * i] = 0.01
    bad_q = {"pose": {"pose": {"orientation": {"z": 0.5, "w": 0.5}}, "covariance": cov}}
    with pytest.raises(Exception, match="orientation"):
        robot.call("/localization_node/relocalization", bad_q)
    asym = list(cov)
    asym[1] = 0.004
    with pytest.raises(Exception, match="symmetric"):
        robot.call("/localization_node/relocalization", {"pose": {"covariance": asym}})
    neg = list(cov)
    neg[1] = neg[6] = 0.5
    with pytest.raises(Exception, match="positive semi-definite"):
        robot.call("/localization_node/relocalization", {"pose": {"covariance": neg}})
    with pytest.raises(Exception, match="finite"):
        robot.call(
            "/localization_node/relocalization",
            {"pose": {"pose": {"position": {"x": float("nan")}}, "covariance": cov}},
        )
    assert sorted(p.name for p in (state / "maps").iterdir()) == files
    assert robot.call("/map_manager/get_map_name").data == "room"


def relocalize(robot: Robot, guess: Pose2, sigma_xy: float = 0.3, sigma_yaw: float = 0.4) -> Any:
    cov = [0.0] * 36
    cov[0] = cov[7] = sigma_xy**2
    cov[35] = sigma_yaw**2
    return robot.call(
        "/localization_node/relocalization",
        {
            "pose": {
                "pose": {
                    "position": {"x": guess[0], "y": guess[1]},
                    "orientation": {"z": math.sin(guess[2] / 2), "w": math.cos(guess[2] / 2)},
                },
                "covariance": cov,
            }
        },
    )


def follow(
    b: SimBackend, robot: Robot, poses: Poses, frame: Pose2, route: list[tuple[float, float]]
) -> np.ndarray:
    """Relocalize 0.5 m and 20 degrees off, drive ``route`` (world) at up to 0.5 m/s;
    the errors of chassis_pose (in a map whose frame is ``frame`` in the world) against
    the ground truth from 3 s of driving on, (m, rad) per sample."""
    truth = relative(frame, poses.latest_truth())
    r = relocalize(robot, compose(truth, (0.4, -0.3, math.radians(20))))
    assert r.success, r.message
    t_drive = b.robot.time
    for wp in route:
        drive_to(b, robot, poses, wp, speed=0.5)
    stop(b, robot)
    after = [(e, relative(frame, t)) for e, t in poses.pairs(int((t_drive + 3.0) * 1e9))]
    assert len(after) > 100
    return np.array([(math.dist(e[:2], t[:2]), abs(wrap(e[2] - t[2]))) for e, t in after])


def test_localization_converges_and_follows_the_ground_truth(
    nav: tuple[SimBackend, Robot, Path],
) -> None:
    b, robot, _ = nav
    poses = Poses(robot)
    sim_wait(b, 0.5)
    err = follow(b, robot, poses, (0.0, 0.0, 0.0), [(-1.0, 0.5), (1.0, -1.0), (0.0, 0.0)])
    assert np.sqrt(np.mean(err[:, 0] ** 2)) <= 0.05, "5 cm RMS"
    assert np.degrees(np.sqrt(np.mean(err[:, 1] ** 2))) <= 2.0, "2 degrees RMS"
    for s in poses.subs:
        s.undeclare()


@pytest.mark.timeout(600)
def test_map_by_driving_then_localize_on_the_new_map(nav: tuple[SimBackend, Robot, Path]) -> None:
    b, robot, state = nav
    poses = Poses(robot)
    sim_wait(b, 0.5)
    result, fb = switch(robot, 3)
    assert result.success, result.message
    assert "stopping localization_node" in fb and "starting mapping_node" in fb
    # the last step's feedback and the result cross on different paths: it may come after
    assert wait_until(lambda: any("started mapping_node" in s for s in fb), 10), fb
    av = availability(robot)  # the info follows the mode
    assert av["/mapping_node/start_mapping"] and not av["/localization_node/relocalization"]
    assert not av["/feedback/chassis_pose"]  # until mapping starts (ruling 14)
    with pytest.raises(Exception, match="AUTONOMOUS or TELEOPERATION or ACT"):
        robot.call("/localization_node/start_localization")
    r = robot.call("/mapping_node/start_mapping")
    assert not r.success and "set_map_name" in r.message
    r = robot.call("/mapping_node/set_map_name", {"map_name": "room"})
    assert not r.success and "exists already" in r.message
    r = robot.call("/mapping_node/finish_mapping")
    assert not r.success and "not running" in r.message
    assert robot.call("/mapping_node/set_map_name", {"map_name": "lab"}).success
    start = poses.latest_truth()  # the new map's frame is where mapping starts
    assert robot.call("/mapping_node/start_mapping").success
    r = robot.call("/mapping_node/start_mapping")
    assert not r.success and "runs already" in r.message
    t0 = b.robot.time
    for wp in LOOP:
        drive_to(b, robot, poses, wp)
    stop(b, robot)
    # while mapping, chassis_pose is the SLAM pose in the new map
    slam = [(e, relative(start, tr)) for e, tr in poses.pairs(int(t0 * 1e9))]
    assert len(slam) > 100
    assert max(math.dist(e[:2], t[:2]) for e, t in slam[-50:]) < 0.1
    r = robot.call("/mapping_node/finish_mapping", timeout=120)
    assert r.success, r.message
    store = MapStore(state / "maps")
    assert store.names() == ["lab", "room"]
    assert robot.call("/map_manager/get_map_name").data == "room"  # saved, not loaded
    # the mapped walls lie on the world's: compare in the world frame
    lab = store.load("lab")
    ref = reference_map(scene_model("room"))
    occ = np.argwhere(lab.cells == OCCUPIED)
    pts = np.stack(
        [lab.origin[0] + (occ[:, 1] + 0.5) * 0.05, lab.origin[1] + (occ[:, 0] + 0.5) * 0.05], 1
    )
    world = transform(start, pts)
    near_ref = DistanceField(ref.cells == OCCUPIED, ref.resolution, ref.origin[:2], 1.0)
    d = near_ref.nearest(world)
    assert np.mean(d <= 0.05) > 0.95, "walls within 5 cm of the reference, none doubled"

    result, fb = switch(robot, 1)
    assert result.success and "stopping mapping_node" in fb and "starting localization_node" in fb
    assert robot.call("/map_manager/load_map", {"map_name": "lab"}).success
    assert robot.call("/map_manager/get_map_name").data == "lab"
    err = follow(b, robot, poses, start, [(-1.0, 0.5), (0.0, 0.0)])
    assert np.sqrt(np.mean(err[:, 0] ** 2)) <= 0.05, "5 cm RMS"
    assert np.degrees(np.sqrt(np.mean(err[:, 1] ** 2))) <= 2.0, "2 degrees RMS"
    for s in poses.subs:
        s.undeclare()
