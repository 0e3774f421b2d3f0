"""The simulated robot and the controller core, in real MuJoCo physics."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pytest

import schemas as S
from backends.sim import SimBackend
from gateway.client import Robot, ServiceError
from gateway.control.kinematics import ARM_IDX, pose_to_se3
from gateway.robot import limits_from_description

from .conftest import wait_until
from .sim_helpers import HOME_Q, move, prop, recording, sim_gateway, sim_until, sim_wait

LIMITS = limits_from_description()


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    # The streaming watchdog counts the robot's time, which runs several times faster
    # than the wall clock here: 1 s of it (not the default 0.2) leaves a loaded machine
    # time to deliver a stream's next frame after the goal's reply.
    yield from sim_gateway(tmp_path_factory.mktemp("sim"), speed=0, stream_watchdog=1.0)


@pytest.fixture
def bot(sim: tuple[SimBackend, Robot]) -> Iterator[tuple[SimBackend, Robot]]:
    """The shared robot, brought back to a known state before each test."""
    backend, robot = sim
    move(robot, "StopMove", "WholeBody")
    for name, value in (
        ("ClearError", ""),
        ("EnableSleep", "0"),
        ("SwitchRunMode", "0"),
        ("SpeedRatio", "1"),
        ("SafeLevel", "0.5"),
    ):
        assert prop(robot, name, value).success
    backend.robot.release()
    sim_wait(backend, 0.05)
    res = move(robot, "MoveJoint", "WholeBody", HOME_Q.tolist())
    assert res.success, res.message
    yield backend, robot
    backend.robot.release()


def q_of(backend: SimBackend) -> np.ndarray:
    return backend.robot.read()[1].copy()


def test_state_topics_tell_the_truth(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    st = robot.next("/feedback/robot_server_state", timeout=10)
    js = robot.next("/feedback/joint", timeout=10)
    assert js.name == list(S.JOINT_NAMES) and len(js.effort) == 20
    assert st.status == "Idle" and st.run_mode == "Position"
    assert st.motor_status == ["OP"] * 20 and st.motor_error_code == [0] * 20
    assert len(st.force_sensor) == 12 and len(st.ee_pose) == 14
    assert all(30 < t < 40 for t in st.motor_temperature)
    # ee_pose and torso pose are the physics' own frames
    site = backend.robot.site_pos("left_ft")
    assert np.allclose(st.ee_pose[:3], site, atol=5e-3)
    assert st.torso_pose_X_Z_RY[1] == pytest.approx(1.13, abs=5e-3)
    assert abs(js.header.stamp.to_seconds() - backend.robot.time) < 1.0
    assert robot.info.clock == "sim" and robot.info.backend == "mujoco"


@pytest.mark.parametrize("group", ["Primary", "Secondary", "BothArms", "Torso", "WholeBody"])
def test_move_joint_reaches_its_target(bot: tuple[SimBackend, Robot], group: str) -> None:
    backend, robot = bot
    idx = np.array([S.JOINT_NAMES.index(n) for n in S.MOTION_GROUPS[group]])
    rng = np.random.default_rng(len(group))
    # the pitch chain carries the upper body: small leans, or the ankle cannot hold it
    amplitude = np.where(idx < 3, 0.08, 0.3)
    target = HOME_Q[idx] + rng.uniform(-1, 1, len(idx)) * amplitude
    target = np.clip(target, LIMITS.lower[idx] + 0.05, LIMITS.upper[idx] - 0.05)
    res = move(robot, "MoveJoint", group, target.tolist())
    assert res.success and res.request_id > 0
    sim_wait(backend, 0.1)
    assert np.max(np.abs(q_of(backend)[idx] - target)) < 1e-3


def _line_deviation(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = (b - a) / np.linalg.norm(b - a)
    rel = points - a
    along = np.clip(rel @ d, 0, np.linalg.norm(b - a))
    return float(np.max(np.linalg.norm(rel - np.outer(along, d), axis=1)))


@pytest.mark.parametrize("group", ["Primary", "Secondary", "BothArms"])
def test_move_line_is_straight_and_exact(bot: tuple[SimBackend, Robot], group: str) -> None:
    backend, robot = bot
    sides = {"Primary": ["left"], "Secondary": ["right"], "BothArms": ["left", "right"]}[group]
    st = robot.next("/feedback/robot_server_state", timeout=10)
    starts, targets, target = {}, {}, []
    for side in sides:
        k = 0 if side == "left" else 7
        pose = st.ee_pose[k : k + 7]
        starts[side] = np.array(pose[:3])
        goal = starts[side] + np.array([0.08, 0.05 if side == "left" else -0.05, -0.06])
        # and a 0.3 rad turn about the base z axis (outwards, mirrored for the right arm)
        yaw = 0.3 if side == "left" else -0.3
        R = pin.utils.rpyToMatrix(0, 0, yaw) @ pose_to_se3(pose).rotation
        qt = pin.Quaternion(R)
        targets[side] = (goal, R)
        target += [*goal.tolist(), qt.w, qt.x, qt.y, qt.z]
    with recording(backend, lambda r: (r.site_pos("left_ft"), r.site_pos("right_ft"))) as rec:
        res = move(robot, "MoveLine", group, target)
    assert res.success, res.message
    sim_wait(backend, 0.1)
    backend.kin.forward(q_of(backend))
    for side in sides:
        T = backend.kin.tool_se3(side)
        goal, R = targets[side]
        assert np.linalg.norm(T.translation - goal) < 1e-3
        assert np.linalg.norm(pin.log3(T.rotation.T @ R)) < 0.01
        path = np.array([s[0 if side == "left" else 1] for s in rec.samples])
        assert _line_deviation(path, starts[side], goal) < 2e-3


def test_move_line_torso(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    res = move(robot, "MoveLine", "Torso", [0.05, 1.10, 0.1])
    assert res.success, res.message
    sim_wait(backend, 0.1)
    x, z, ry = backend.kin.torso_pose(q_of(backend))
    assert abs(x - 0.05) < 1e-3 and abs(z - 1.10) < 1e-3 and abs(ry - 0.1) < 0.01


def test_limits_and_speed_ratio(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    target = HOME_Q.copy()
    target[ARM_IDX["left"]] += 0.5
    target[[0, 1, 2]] = [0.2, -0.3, 0.2]
    target = np.clip(target, LIMITS.lower + 0.05, LIMITS.upper - 0.05)
    with recording(backend, lambda r: (r.time, r.read()[2].copy())) as rec:
        assert move(robot, "MoveJoint", "WholeBody", target.tolist()).success
    qd = np.array([s[1] for s in rec.samples])
    assert np.all(np.abs(qd) <= LIMITS.velocity * 1.05)
    acc = np.diff(qd, axis=0) / backend.robot.dt
    assert np.all(np.abs(acc) <= LIMITS.acceleration * 1.3)
    fast = moving_for(rec.samples)
    assert prop(robot, "SpeedRatio", "0.1").success
    with recording(backend, lambda r: (r.time, r.read()[2].copy())) as rec:
        assert move(robot, "MoveJoint", "WholeBody", HOME_Q.tolist()).success
    slow = moving_for(rec.samples)
    assert 8.0 < slow / fast < 12.0


def moving_for(samples: list[tuple[float, np.ndarray]]) -> float:
    """How long the joints moved, in the robot's time: from the first cycle with a joint
    faster than 1 mrad/s to the last (the goal's round trip, which a loaded machine
    stretches in robot time at speed 0, is not the motion's)."""
    t = [ti for ti, qd in samples if np.max(np.abs(qd)) > 1e-3]
    assert t, "nothing moved"
    return t[-1] - t[0]


def test_queue_order_and_ids(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    first = prop(robot, "SpeedRatio", "0.5").request_id
    targets = [[0.1, -0.1, 0.05], [0.0, 0.0, 0.0], [-0.1, 0.1, -0.05]]
    goals = [
        robot.send_goal(
            "/control/move_robot", {"type": "MoveJoint", "motion_group": "Torso", "target": t}
        )
        for t in targets
    ]
    results = [g.result(timeout=60).result for g in goals]
    assert [r.request_id for r in results] == [first + 1, first + 2, first + 3]
    assert all(r.success for r in results)
    st = robot.next("/feedback/robot_server_state", timeout=5)
    assert st.latest_queued_id == first + 3 and st.latest_finished_id == first + 3
    assert np.max(np.abs(q_of(backend)[:3] - targets[-1])) < 1e-3


def test_stop_move_decelerates_and_drops_the_queue(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    assert prop(robot, "SpeedRatio", "0.1").success
    target = (HOME_Q[ARM_IDX["left"]] + 0.6).tolist()
    running = robot.send_goal(
        "/control/move_robot", {"type": "MoveJoint", "motion_group": "Primary", "target": target}
    )
    queued = robot.send_goal(
        "/control/move_robot",
        {
            "type": "MoveJoint",
            "motion_group": "Primary",
            "target": HOME_Q[ARM_IDX["left"]].tolist(),
        },
    )
    assert sim_until(
        backend,
        lambda: backend.controller.active is not None and backend.controller.active.progress > 0.2,
    )
    stop = move(robot, "StopMove", "WholeBody")
    assert stop.success
    r1, r2 = running.result(timeout=30).result, queued.result(timeout=30).result
    assert not r1.success and "StopMove" in r1.message
    assert not r2.success and "StopMove" in r2.message
    sim_wait(backend, 0.2)
    q = q_of(backend)[ARM_IDX["left"]]
    assert np.max(np.abs(backend.robot.read()[2])) < 1e-2  # at rest
    assert np.max(np.abs(q - np.array(target))) > 0.05  # short of the target


def test_joint_position_topic(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    robot.publish(
        "/control/joint_position", {"name": ["NECK1", "LEFT_J7"], "position": [0.4, -0.5]}
    )
    assert sim_until(
        backend,
        lambda: abs(q_of(backend)[4] - 0.4) < 1e-3 and abs(q_of(backend)[12] + 0.5) < 1e-3,
        seconds=5,
    )


def test_streaming_watchdog_and_finish(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    res = move(robot, "StartJointStreaming", "Primary")
    assert res.success
    rid = res.request_id
    base = HOME_Q[ARM_IDX["left"]]
    for k in range(5):
        robot.publish(
            "/control/streaming_command",
            {"request_id": rid, "position": (base + 0.02 * k).tolist()},
        )
    # then silence: the watchdog closes the stream and the robot holds
    assert sim_until(backend, lambda: backend.controller.active is None, seconds=2)
    st = robot.next("/feedback/robot_server_state", timeout=5)
    assert st.latest_finished_id == rid
    events = robot.events()
    robot.publish("/control/streaming_command", {"request_id": rid, "position": base.tolist()})
    assert wait_until(lambda: events.latest() is not None)
    assert events.latest().code == "no_stream"
    res = move(robot, "StartJointStreaming", "Primary")
    robot.publish(
        "/control/streaming_command",
        {
            "request_id": res.request_id,
            "streaming_finished": True,
            "position": (base + 0.1).tolist(),
        },
    )
    assert sim_until(
        backend,
        lambda: np.max(np.abs(q_of(backend)[ARM_IDX["left"]] - (base + 0.1))) < 1e-3,
        seconds=5,
    )
    assert backend.controller.active is None


def test_ee_streaming(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    st = robot.next("/feedback/robot_server_state", timeout=5)
    res = move(robot, "StartEEPoseStreaming", "Secondary")
    pose = list(st.ee_pose[7:14])
    goal = pose.copy()
    goal[2] += 0.05
    for k in range(1, 11):
        p = pose.copy()
        p[2] += 0.005 * k
        robot.publish(
            "/control/streaming_command",
            {"request_id": res.request_id, "position": p, "streaming_finished": k == 10},
        )
        sim_wait(backend, 0.01)
    assert sim_until(
        backend, lambda: abs(backend.robot.site_pos("right_ft")[2] - goal[2]) < 1e-3, seconds=5
    )


def test_drag_yields_and_stays(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    assert prop(robot, "EnableDrag", "1").success
    assert robot.next("/feedback/robot_server_state", where=lambda s: s.run_mode == "Drag")
    q0 = q_of(backend)
    backend.robot.push("left_forearm", (0.0, 0.0, 15.0))
    sim_wait(backend, 0.5)
    backend.robot.release()
    sim_wait(backend, 1.5)
    q1 = q_of(backend)
    sim_wait(backend, 1.0)
    q2 = q_of(backend)
    moved = np.max(np.abs(q1[ARM_IDX["left"]] - q0[ARM_IDX["left"]]))
    assert moved > 0.05  # it yielded
    assert np.max(np.abs(q2 - q1)) < 0.01  # and stays where it was left
    r = move(robot, "MoveJoint", "Primary", HOME_Q[ARM_IDX["left"]].tolist())
    assert not r.success and "drag" in r.message
    assert prop(robot, "EnableDrag", "0").success


def _deflection(backend: SimBackend, robot: Robot, stiffness: str) -> float:
    assert prop(robot, "JointStiffness", stiffness).success
    assert prop(robot, "JointDamping", "5").success
    assert prop(robot, "SwitchRunMode", "1").success
    sim_wait(backend, 0.3)
    q0 = q_of(backend)
    backend.robot.push("left_forearm", (0.0, 0.0, 20.0))
    sim_wait(backend, 1.5)
    q1 = q_of(backend)
    backend.robot.release()
    assert prop(robot, "SwitchRunMode", "0").success
    assert move(robot, "MoveJoint", "WholeBody", HOME_Q.tolist()).success
    return float(np.linalg.norm(q1[ARM_IDX["left"]] - q0[ARM_IDX["left"]]))


def test_stiffer_deflects_less(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    soft = _deflection(backend, robot, "40")
    stiff = _deflection(backend, robot, "160")
    assert soft > 0.02
    assert stiff < soft / 2.5  # about four times stiffer, about four times less


def test_collision_stops_and_clear_error_recovers(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    assert prop(robot, "SpeedRatio", "0.3").success
    goal = robot.send_goal(
        "/control/move_robot",
        {
            "type": "MoveJoint",
            "motion_group": "Primary",
            "target": (HOME_Q[ARM_IDX["left"]] + 0.5).tolist(),
        },
    )
    assert sim_until(backend, lambda: backend.controller.active is not None)
    backend.robot.push("left_forearm", (0.0, -120.0, 0.0))
    res = goal.result(timeout=30).result
    backend.robot.release()
    assert not res.success and "collision" in res.message
    st = robot.next("/feedback/robot_server_state", timeout=5, where=lambda s: s.status == "Error")
    assert st.latest_errordrop_id == res.request_id
    assert any(c == 20 for c in st.motor_error_code)
    refused = move(robot, "MoveJoint", "Primary", HOME_Q[ARM_IDX["left"]].tolist())
    assert not refused.success and "ClearError" in refused.message
    assert prop(robot, "ClearError").success
    assert (
        robot.next(
            "/feedback/robot_server_state", timeout=5, where=lambda s: s.status == "Idle"
        ).motor_error_code
        == [0] * 20
    )
    assert move(robot, "MoveJoint", "Primary", HOME_Q[ARM_IDX["left"]].tolist()).success


def test_sleep_disables_and_wake_holds(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    assert prop(robot, "EnableSleep", "1").success
    s = robot.next("/feedback/robot_server_state", where=lambda s: s.run_mode == "Sleep")
    assert max(abs(t) for t in s.joint_torque) == 0.0
    q0 = q_of(backend)
    sim_wait(backend, 0.5)
    assert np.max(np.abs(q_of(backend) - q0)) < 0.02  # the brakes hold
    r = move(robot, "MoveJoint", "Torso", [0.0, 0.0, 0.0])
    assert not r.success and "sleeps" in r.message
    assert prop(robot, "EnableSleep", "0").success
    q1 = q_of(backend)
    sim_wait(backend, 0.5)
    assert np.max(np.abs(q_of(backend) - q1)) < 2e-3


def test_bad_commands_change_nothing(bot: tuple[SimBackend, Robot]) -> None:
    backend, robot = bot
    q0 = q_of(backend)
    # beyond a joint's own range (but within [-pi, pi]): refused at planning
    beyond = HOME_Q[ARM_IDX["left"]].copy()
    beyond[3] = 1.0  # LEFT_J4's range ends at 0.1
    r = move(robot, "MoveJoint", "Primary", beyond.tolist())
    assert not r.success and "target[3]" in r.message and "LEFT_J4" in r.message
    far = [1.5, 0.3, 1.2, 1.0, 0.0, 0.0, 0.0]
    r = move(robot, "MoveLine", "Primary", far)
    assert not r.success and r.message.startswith("target: the left")  # and why
    r = move(robot, "MoveLine", "Torso", [0.0, 2.0, 0.0])
    assert not r.success and "out of reach" in r.message
    with pytest.raises(ServiceError) as exc:
        robot.node.query(
            robot.node.key("/control/set_property_sim"),
            S.SetProperty_Response,
            {"property_type": "SpeedRatio", "value": "2"},
        )
    assert exc.value.field == "value"
    events = robot.events()
    robot.node.publisher("/control/joint_position_sim", "command").put(
        {"name": ["LEFT_J4"], "position": [1.0]}
    )
    assert wait_until(lambda: events.latest() is not None)
    assert events.latest().field == "position[0]" and "LEFT_J4" in events.latest().message
    sim_wait(backend, 0.2)
    assert np.max(np.abs(q_of(backend) - q0)) < 1e-3
    st = robot.next("/feedback/robot_server_state", timeout=5)
    assert st.status == "Idle"


def test_tcp_moves_the_tool_frame(bot: tuple[SimBackend, Robot]) -> None:
    _, robot = bot
    st = robot.subscribe("/feedback/robot_server_state")
    before = st.wait(timeout=5).ee_pose[:3]
    assert prop(robot, "TcpPrimary", "0, 0, -0.1, 1, 0, 0, 0").success
    after = st.wait(
        timeout=5,
        where=lambda s: (
            abs(s.ee_pose[0] - before[0]) > 1e-4 or abs(s.ee_pose[2] - before[2]) > 1e-4
        ),
    ).ee_pose[:3]
    st.close()
    assert math.dist(before, after) == pytest.approx(0.1, abs=1e-3)
    assert prop(robot, "TcpPrimary", "0, 0, 0, 1, 0, 0, 0").success


def test_a_motion_waits_for_the_joints_still_moving(bot: tuple[SimBackend, Robot]) -> None:
    """A MoveJoint right behind a joint_position command starts once the neck arrives,
    rather than freezing a joint that is still moving (which faulted once)."""
    backend, robot = bot
    robot.publish("/control/joint_position", {"name": ["NECK1"], "position": [0.6]})
    assert sim_until(backend, lambda: abs(backend.robot.read()[2][4]) > 0.1, seconds=2)
    res = move(robot, "MoveJoint", "Torso", [0.05, -0.05, 0.0])
    assert res.success, res.message
    assert abs(q_of(backend)[4] - 0.6) < 1e-3
    assert robot.next("/feedback/robot_server_state").status == "Idle"


def test_a_scaled_cmd_vel_is_said_once_per_change(bot: tuple[SimBackend, Robot]) -> None:
    """cmd_vel (1, 1) would run a wheel over 1 m/s: the base gets it scaled down as a
    whole, and ``_gateway/events`` says so once, not once per command (issue 22.7)."""
    backend, robot = bot
    seen: list[S.Event] = []

    def drive(x: float, z: float, n: int) -> None:
        for _ in range(n):
            robot.publish("/control/cmd_vel", {"linear": {"x": x}, "angular": {"z": z}})
            sim_wait(backend, 0.02)

    def scaled() -> list[S.Event]:
        return [e for e in seen if e.code == "scaled"]

    events = robot.events(seen.append)
    try:
        drive(1.0, 1.0, 10)
        assert wait_until(lambda: bool(scaled()), 10), seen
        drive(1.0, 1.0, 5)
        drive(0.3, 0.0, 5)  # within the wheels' range: nothing to say
        # a refused command's record comes after those of the commands before it (one
        # publisher, in order): once it is here, so is every "scaled", one, not 15
        robot.node.publisher("/control/cmd_vel", "command").put({"linear": {"x": 5.0}})
        assert wait_until(lambda: any(e.code == "out_of_range" for e in seen), 10), seen
        assert len(scaled()) == 1, scaled()
        ev = scaled()[0]
        assert ev.source == "/control/cmd_vel" and ev.level == "info"
        assert "scaled to 0.8" in ev.message and "1 m/s" in ev.message, ev.message
        drive(1.0, 1.0, 3)  # scaled again after a change: said again
        assert wait_until(lambda: len(scaled()) == 2, 10), scaled()
    finally:
        drive(0.0, 0.0, 1)
        events.close()
