"""StopMove without a motion group stops the whole robot (ruling 24), over Zenoh.

Both arms run one long MoveJoint (BothArms); a goal ``{type: StopMove}`` with no
``motion_group`` is accepted, ends the motion, and both arms come to rest within the
deceleration the robot's joint limits allow (tests/stopping.py). The same over ROS, with
the ROS default goal (``motion_group = ""``), is in tests/test_ros2.py.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from backends.sim import SimBackend
from gateway.client import Robot
from gateway.control.kinematics import ARM_IDX
from schemas import STATUS_SUCCEEDED

from .sim_helpers import prop, recording, sim_gateway, sim_until
from .stopping import BOTH_ARMS_FAR, check_arms_stopped


@pytest.fixture
def sim(tmp_path: Path) -> Iterator[tuple[SimBackend, Robot]]:
    # real time: the stop's own delay (a query) counts in robot seconds as it would
    yield from sim_gateway(tmp_path, speed=1.0)


def both_arms_moving(b: SimBackend, fast: float = 0.2) -> bool:
    qd = b.robot.read()[2]
    return all(float(np.max(np.abs(qd[idx]))) > fast for idx in ARM_IDX.values())


@pytest.mark.slow
@pytest.mark.parametrize("goal", [{"type": "StopMove"}, {"type": "StopMove", "motion_group": ""}])
def test_stop_move_without_a_group_stops_both_arms(
    sim: tuple[SimBackend, Robot], goal: dict[str, str]
) -> None:
    b, robot = sim
    assert prop(robot, "SpeedRatio", "1").success and prop(robot, "SafeLevel", "0.5").success
    target = list(BOTH_ARMS_FAR)
    with recording(b, lambda plant: (plant.time, plant.read()[2].copy())) as rec:
        running = robot.send_goal(
            "/control/move_robot",
            {"type": "MoveJoint", "motion_group": "BothArms", "target": target},
        )
        assert sim_until(b, lambda: both_arms_moving(b), 10.0), b.robot.read()[2]
        t_stop = b.robot.time
        stop = robot.action("/control/move_robot", goal, timeout=30)
        assert stop.status == STATUS_SUCCEEDED and stop.result.success, stop
        r = running.result(timeout=30)
        assert not r.result.success and "StopMove" in r.result.message
        sim_until(b, lambda: False, 1.0)  # a second of robot time at rest
    took = check_arms_stopped(rec.samples, t_stop)
    print(f"both arms at rest after {took} s of robot time")
    # the stop came before the target: both arms are short of it
    q = b.robot.read()[1]
    for k, idx in enumerate(ARM_IDX.values()):
        assert np.max(np.abs(q[idx] - np.array(target[7 * k : 7 * k + 7]))) > 0.05
    st = robot.next("/feedback/robot_server_state", timeout=10)
    assert st.latest_errordrop_id == r.result.request_id


def test_a_property_refused_by_the_robots_state_takes_no_id(
    sim: tuple[SimBackend, Robot],
) -> None:
    """Ruling 25 over Zenoh: TcpPrimary while a motion runs is refused with request_id 0
    (no id taken: the next accepted request gets the id after the last one given),
    ``success = false`` and the reason; latest_errordrop_id does not move (it is for
    motions, ruling 23). The same over ROS is in tests/test_ros2.py."""
    b, robot = sim
    before = prop(robot, "SpeedRatio", "1")
    assert before.success and before.request_id >= 1
    running = robot.send_goal(
        "/control/move_robot",
        {"type": "MoveJoint", "motion_group": "BothArms", "target": list(BOTH_ARMS_FAR)},
    )
    try:
        assert sim_until(b, lambda: both_arms_moving(b, 0.05), 10.0)
        st0 = robot.next("/feedback/robot_server_state", timeout=10)
        refused = prop(robot, "TcpPrimary", "0, 0, 0.1, 1, 0, 0, 0")
        assert (refused.request_id, refused.success) == (0, False), refused
        assert "TcpPrimary cannot change while a motion runs" in refused.message
        st1 = robot.next("/feedback/robot_server_state", timeout=10)
        assert st1.latest_errordrop_id == st0.latest_errordrop_id
    finally:
        running.result(timeout=30)
    after = prop(robot, "SpeedRatio", "1")
    # the motion took the id after ``before``; the refusal took none
    assert after.success and after.request_id == before.request_id + 2, (before, after)
