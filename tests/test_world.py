"""Hands, grippers, the swerve base, odometry, IMU and lidars, in the simulated room."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import schemas as S
from backends.sim import SimBackend
from backends.sim.chassis import WATCHDOG_S
from backends.sim.world import GRASP_BOX
from gateway.client import Robot

from .conftest import wait_until
from .sim_helpers import HOME_Q, move, prop, sim_gateway, sim_until, sim_wait


def _sim(tmp: Path, **kw: Any) -> Iterator[tuple[SimBackend, Robot]]:
    yield from sim_gateway(tmp, speed=0, **kw)


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    yield from _sim(tmp_path_factory.mktemp("room"), end_effector="left=hand,right=gripper")


def base_pose(b: SimBackend) -> tuple[float, float, float]:
    """Ground truth: x, y, yaw of the base in the world."""
    q = b.robot.data.qpos
    w, x, y, z = q[3:7]
    return float(q[0]), float(q[1]), math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def base_velocity(b: SimBackend) -> tuple[float, float]:
    """Ground truth: forward speed (m/s, base frame) and yaw rate (rad/s)."""
    v = b.robot.data.qvel
    yaw = base_pose(b)[2]
    return float(math.cos(yaw) * v[0] + math.sin(yaw) * v[1]), float(v[5])


def park(b: SimBackend) -> None:
    """Put the base back at the room's origin, at rest (done in the loop's thread)."""
    done: list[bool] = []

    def hook(robot: Any) -> None:
        if not done:
            d = robot.data
            d.qpos[0:7] = [0, 0, d.qpos[2], 1, 0, 0, 0]
            d.qvel[0:6] = 0.0
            done.append(True)

    b.on_cycle(hook)
    assert sim_until(b, lambda: bool(done), seconds=1)
    b._hooks.remove(hook)
    sim_wait(b, 0.3)


def drive(b: SimBackend, robot: Robot, seconds: float, twist: dict[str, Any]) -> None:
    """Publish the twist every 0.1 s of simulated time for ``seconds``."""
    t_end = b.robot.time + seconds
    while b.robot.time < t_end:
        robot.publish("/control/cmd_vel", twist)
        sim_wait(b, 0.1)


def test_lidars_see_the_walls(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    front = robot.next("/laser_scan/front", timeout=10)
    rear = robot.next("/laser_scan/rear", timeout=10)
    assert front.header.frame_id == "laser_forward_link"
    assert rear.header.frame_id == "laser_back_link"
    n = len(front.ranges)
    assert n == round((front.angle_max - front.angle_min) / front.angle_increment) + 1
    x, y, _ = base_pose(b)
    mid = n // 2  # straight ahead of each lidar
    assert front.ranges[mid] == pytest.approx(5.0 - 0.05 - (x + 0.31), abs=0.05)
    assert rear.ranges[mid] == pytest.approx((x - 0.31) + 3.0 - 0.05, abs=0.05)
    left = round((math.pi / 2 - front.angle_min) / front.angle_increment)
    assert front.ranges[left] == pytest.approx(3.0 - 0.05 - y, abs=0.05)


def test_imu_at_rest_and_in_a_turn(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    park(b)
    imu = robot.next("/imu/chassis/refined", timeout=10)
    assert imu.header.frame_id == "imu_chassis_link"
    assert imu.linear_acceleration.z == pytest.approx(9.81, abs=0.15)
    assert abs(imu.angular_velocity.z) < 0.02
    assert imu.angular_velocity_covariance[0] > 0
    drive(b, robot, 2.5, {"angular": {"z": 0.5}})
    imu = robot.next("/imu/chassis/refined")
    assert imu.angular_velocity.z == pytest.approx(0.5, abs=0.05)
    q = imu.orientation
    assert math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2) == pytest.approx(1.0, abs=1e-6)
    assert sim_until(b, lambda: abs(base_velocity(b)[1]) < 0.01, seconds=3)


def test_cmd_vel_tracks_and_the_watchdog_stops(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    park(b)
    drive(b, robot, 2.0, {"linear": {"x": 0.4}})
    v, w = base_velocity(b)
    assert v == pytest.approx(0.4, abs=0.04) and abs(w) < 0.05
    odom = robot.next("/feedback/odom")
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_footprint"
    assert odom.twist.twist.linear.x == pytest.approx(0.4, abs=0.04)
    t_last = b.robot.time
    sim_wait(b, WATCHDOG_S * 0.6)
    assert base_velocity(b)[0] > 0.3  # still going: the watchdog has not fired yet
    assert sim_until(b, lambda: abs(base_velocity(b)[0]) < 0.01, seconds=3)
    assert b.robot.time - t_last < WATCHDOG_S + 1.0  # the watchdog, then deceleration


def test_omni_modules_steer_the_base(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    park(b)
    angle = 0.5
    t_end = b.robot.time + 2.0
    while b.robot.time < t_end:
        robot.publish("/control/omni_chassis", {"position": [angle] * 4, "speed": [0.3] * 4})
        sim_wait(b, 0.1)
    motors = robot.next("/feedback/omni_chassis_motors")
    assert np.allclose(motors.position, [angle] * 4, atol=0.02)
    assert np.allclose(motors.speed, [0.3] * 4, atol=0.03)
    vel = b.robot.data.qvel
    yaw = base_pose(b)[2]
    assert math.atan2(vel[1], vel[0]) - yaw == pytest.approx(angle, abs=0.05)
    assert sim_until(b, lambda: math.hypot(*b.robot.data.qvel[:2]) < 0.01, seconds=3)


def test_odometry_drifts_within_a_bound(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    park(b)

    def planar(x: float, y: float, qz: float, qw: float) -> tuple[float, float, float]:
        return x, y, 2 * math.atan2(qz, qw)

    def rel(a: tuple[float, float, float], c: tuple[float, float, float]) -> np.ndarray:
        """c in the frame of a (the start): frames of odom and world need not agree."""
        dx, dy = c[0] - a[0], c[1] - a[1]
        ca, sa = math.cos(a[2]), math.sin(a[2])
        return np.array([ca * dx + sa * dy, -sa * dx + ca * dy])

    def odom() -> tuple[float, float, float]:
        p = robot.next("/feedback/odom").pose.pose
        return planar(p.position.x, p.position.y, p.orientation.z, p.orientation.w)

    o0, t0 = odom(), base_pose(b)
    # an arc to the right, clear of the table (to the left) and the shelf
    drive(b, robot, 5.0, {"linear": {"x": 0.5}, "angular": {"z": -0.2}})
    assert sim_until(b, lambda: abs(base_velocity(b)[0]) < 0.005, seconds=3)
    o1, t1 = odom(), base_pose(b)
    truth, est = rel(t0, t1), rel(o0, o1)
    travelled = float(np.linalg.norm(truth))
    error = float(np.linalg.norm(est - truth))
    assert travelled > 1.5
    assert 0.0 < error < 0.03 * travelled  # it is not the truth, and not far from it


def test_hand_modes(room: tuple[SimBackend, Robot]) -> None:
    _, robot = room
    left = "/feedback/hand/left"
    robot.publish(
        "/control/hand/left", {"name": ["INDEX MCP", "thumbcmc"], "mode": 0, "value": [60, 30]}
    )

    def at(m: Any) -> bool:
        return abs(m.position[2] - 60) < 2 and abs(m.position[1] - 30) < 2

    st = robot.next(left, timeout=20, where=lambda m: at(m) and m.state[2] == S.IDLE)
    assert st.name == list(S.HAND_JOINTS)
    robot.publish("/control/hand/left", {"name": ["MIDDLE MCP"], "mode": 1, "value": [50]})
    moving = robot.next(left, timeout=10, where=lambda m: m.velocity[3] > 30)  # %/s
    assert moving.state[3] == S.RUNNING
    st = robot.next(left, timeout=20, where=lambda m: m.position[3] > 95)
    robot.publish("/control/hand/left", {"name": ["RING MCP"], "mode": 2, "value": [40]})
    # the current closes the finger, to its end stop
    st = robot.next(left, timeout=20, where=lambda m: m.position[4] > 90)
    assert st.current[4] == pytest.approx(40, abs=1)
    robot.publish(
        "/control/hand/left", {"name": ["RING MCP", "MIDDLE MCP"], "mode": 0, "value": [0, 0]}
    )
    robot.next(left, timeout=20, where=lambda m: m.position[4] < 3 and m.position[3] < 3)


def test_a_blocked_finger_stalls(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    # something holds the little finger open while the hand closes it: a torque about
    # the finger's joint axis (its body's y axis), against the closing and above the
    # motor's 0.4 Nm
    body = b.robot.model.body("left_hand_little_mcp").id
    axis = b.robot.data.xmat[body].reshape(3, 3)[:, 1]
    b.robot.push("left_hand_little_mcp", (0.0, 0.0, 0.0), tuple(-0.6 * axis))
    try:
        robot.publish("/control/hand/left", {"name": ["LITTLE MCP"], "mode": 0, "value": [90]})
        st = robot.next("/feedback/hand/left", timeout=20, where=lambda m: m.state[5] == S.STALL)
        assert st.position[5] < 85 and st.current[5] > 95
    finally:
        b.robot.release()
    robot.next(
        "/feedback/hand/left",
        timeout=20,
        where=lambda m: m.state[5] == S.IDLE and m.position[5] > 85,
    )


def test_the_tool_not_fitted_is_unknown(room: tuple[SimBackend, Robot]) -> None:
    _, robot = room
    assert robot.next("/feedback/gripper/left").state == [S.UNKNOWN]
    assert robot.next("/feedback/hand/right").state == [S.UNKNOWN] * 6
    events = robot.events()
    robot.publish("/control/hand/right", {"name": ["INDEX MCP"], "mode": 0, "value": [50]})
    assert wait_until(lambda: events.latest() is not None)
    assert events.latest().code == "not_fitted" and "gripper" in events.latest().message


def test_bad_base_commands_change_nothing(room: tuple[SimBackend, Robot]) -> None:
    b, robot = room
    park(b)
    assert sim_until(b, lambda: math.hypot(*b.robot.data.qvel[:2]) < 0.005, seconds=5)
    x0 = base_pose(b)
    events = robot.events()
    raw = robot.node.publisher("/control/omni_chassis", "command")
    raw.put({"position": [0, 0, 0, 2.0], "speed": [0.5] * 4})
    raw2 = robot.node.publisher("/control/cmd_vel", "command")
    raw2.put({"linear": {"x": float("nan")}})
    assert wait_until(lambda: events.count >= 2)
    assert {events.latest().field} <= {"position[3]", "linear.x"}
    sim_wait(b, 0.5)
    x1 = base_pose(b)
    assert math.hypot(x1[0] - x0[0], x1[1] - x0[1]) < 1e-3


@pytest.fixture(scope="module")
def grasp(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    yield from _sim(tmp_path_factory.mktemp("grasp"), scene="grasp", end_effector="grippers")


def test_grasp_and_lift(grasp: tuple[SimBackend, Robot]) -> None:
    b, robot = grasp
    (bx, by, bz), _, _ = GRASP_BOX
    assert prop(robot, "TcpSecondary", "0, 0, -0.1, 1, 0, 0, 0").success
    robot.publish("/control/gripper/right", {"position": [0]})
    # above the box, the gripper pointing down: a joint move to the IK solution
    b.kin.set_tcp("right", [0, 0, -0.1, 1, 0, 0, 0])
    from gateway.control.kinematics import pose_to_se3

    above = b.kin.clone().ik(HOME_Q, "right", pose_to_se3([bx, by, bz + 0.06, 1, 0, 0, 0]))
    assert above.error < 1e-4
    assert move(robot, "MoveJoint", "Secondary", above.q[13:20].tolist()).success
    down = [bx, by, bz + 0.01, 1, 0, 0, 0]
    res = move(robot, "MoveLine", "Secondary", down)
    assert res.success, res.message
    robot.publish("/control/gripper/right", {"position": [100]})
    st = robot.next("/feedback/gripper/right", timeout=20, where=lambda m: m.state == [S.STALL])
    assert 20 < st.position[0] < 95  # stopped on the box, short of closing
    box = b.robot.model.body("grasp_box").id
    z0 = float(b.robot.data.xpos[box][2])
    res = move(robot, "MoveLine", "Secondary", [bx, by, bz + 0.095, 1, 0, 0, 0])
    assert res.success, res.message
    sim_wait(b, 0.3)
    z1 = float(b.robot.data.xpos[box][2])
    assert z1 - z0 > 0.07  # the box came up with the hand (9 cm), off the stand
    held = robot.next(
        "/feedback/gripper/right", timeout=10, where=lambda m: m.state == [S.STALL]
    )  # still holding it
    assert 20 < held.position[0] < 95
