"""The controller driven directly: the Pinocchio-integrated plant, one cycle at a time.

No threads, no Zenoh, no MuJoCo: each cycle reads the plant, runs ``Controller.update``
and writes the torques back, as the core's loop does; goals and properties go in through
the controller's own methods, as the gateway's threads hand them over.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from backends.pinocchio import PinocchioPlant
from gateway.control.controller import Controller
from gateway.control.kinematics import ARM_IDX, Kinematics
from gateway.control.laws import DEFAULT_STIFFNESS
from gateway.control.modes import RunMode, Status
from gateway.control.motions import Motion
from gateway.robot import HOME, limits_from_description, mjcf
from schemas import JOINT_NAMES, CommandError, MoveRobot_Goal, parse_property

HOME_Q = np.array([HOME[n] for n in JOINT_NAMES])
LEFT = ARM_IDX["left"]
J = {n: i for i, n in enumerate(JOINT_NAMES)}


class Rig:
    """A controller on a plant, stepped by hand; ``watch`` sees every cycle."""

    def __init__(self) -> None:
        self.kin = Kinematics(mjcf(rigid=True), HOME_Q)
        self.plant = PinocchioPlant(self.kin.model.copy(), HOME_Q)
        self.ctl = Controller(
            self.kin, limits_from_description(), self.plant.friction, self.plant.dt, HOME_Q
        )
        self.watch: Callable[[np.ndarray, np.ndarray, np.ndarray, bool], None] | None = None
        self.run(100)  # past Init

    def run(self, cycles: int, until: Callable[[], bool] | None = None) -> int:
        p, c = self.plant, self.ctl
        for k in range(cycles):
            if until is not None and until():
                return k
            t, q, qd, _ = p.read()
            tau, enabled = c.update(t, q, qd)
            p.write(tau, enabled)
            if self.watch is not None:
                self.watch(q, qd, tau, enabled)
            p.step()
        return cycles

    def finish(self, m: Motion, seconds: float = 10.0) -> Motion:
        self.run(round(seconds / self.plant.dt), until=m.done.is_set)
        assert m.done.is_set(), f"motion {m.request_id} still {m.state}"
        return m

    def goal(self, type_: str, group: str = "Primary", target: list[float] | None = None) -> Motion:
        g = MoveRobot_Goal(type=type_, motion_group=group, target=target or [])
        return self.ctl.submit(g, self.ctl.reserve(type_ != "StopMove"))

    def prop(self, name: str, value: str = "") -> tuple[int, bool, str]:
        r = self.ctl.set_property(name, parse_property(name, value))
        self.run(2)  # the loop applies it
        return r

    def settle(self, seconds: float = 0.5) -> None:
        self.run(round(seconds / self.plant.dt))


@pytest.fixture
def rig() -> Rig:
    return Rig()


def left(offset: dict[int, float]) -> list[float]:
    x = HOME_Q[LEFT].copy()
    for k, v in offset.items():
        x[k] += v
    return x.tolist()


@pytest.mark.slow
def test_limits_are_never_exceeded(rig: Rig) -> None:
    lim = rig.ctl.limits  # SpeedRatio 1, SafeLevel 0.5
    worst = {"q": 0.0, "qd": 0.0, "tau": 0.0}

    def watch(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, enabled: bool) -> None:
        worst["q"] = max(worst["q"], float(np.max(lim.lower - q)), float(np.max(q - lim.upper)))
        worst["qd"] = max(worst["qd"], float(np.max(np.abs(qd) - lim.velocity)))
        worst["tau"] = max(worst["tau"], float(np.max(np.abs(tau) - lim.effort)))

    rig.watch = watch
    # to the upper end of the elbow's range and back: the fastest moves the arm makes
    upper = float(lim.upper[LEFT[3]]) - HOME_Q[LEFT[3]] - 1e-3
    lower = float(lim.lower[LEFT[0]]) - HOME_Q[LEFT[0]] + 1e-3
    for target in (left({3: upper, 0: lower}), left({})):
        m = rig.finish(rig.goal("MoveJoint", target=target))
        assert m.success, m.message
    assert worst["q"] <= 1e-6, worst
    assert worst["qd"] <= 0.02 * float(lim.velocity.min()), worst  # tracking, not the plan
    assert worst["tau"] <= 1e-9, worst
    assert np.max(np.abs(rig.plant.q[LEFT] - HOME_Q[LEFT])) < 2e-3


def test_a_target_beyond_a_joint_range_is_refused_and_nothing_moves(rig: Rig) -> None:
    q0 = rig.plant.q.copy()
    with pytest.raises(CommandError, match="beyond LEFT_J4's limits") as e:
        rig.ctl.command_joints(["LEFT_J4"], [0.5])
    assert e.value.code == "out_of_range"
    m = rig.goal("MoveJoint", target=left({3: 2.0}))
    assert m.done.is_set() and not m.success
    rig.settle(0.2)
    assert np.max(np.abs(rig.plant.q - q0)) < 1e-6


@pytest.mark.slow
def test_queue_order_and_ids(rig: Rig) -> None:
    done: list[int] = []
    ms = [rig.goal("MoveJoint", target=left({0: d})) for d in (0.2, -0.1, 0.0)]
    assert all(m.state == "queued" for m in ms)  # planned, in line, none started
    rid, ok, _ = rig.prop("SpeedRatio", "0.8")  # the same counter as the goals
    assert ok
    ids = [m.request_id for m in ms]
    assert ids == sorted(ids) and len(set(ids)) == 3 and rid == ids[-1] + 1

    def watch(*_: object) -> None:
        for m in ms:
            if m.done.is_set() and m.request_id not in done:
                done.append(m.request_id)

    rig.watch = watch
    rig.finish(ms[-1], 20)
    assert done == ids and all(m.success for m in ms)
    s = rig.ctl.take_snapshot(*rig.plant.read())
    assert s.latest_queued_id == ids[-1] and s.latest_finished_id == ids[-1]


def test_stop_move_decelerates_within_the_limits_and_drops_the_queue(rig: Rig) -> None:
    running = rig.goal("MoveJoint", target=left({0: 1.2}))
    queued = rig.goal("MoveJoint", target=left({}))
    rig.run(400)  # well under way
    assert running.state == "running"
    speed = float(np.max(np.abs(rig.plant.v)))
    assert speed > 0.3
    stop = rig.goal("StopMove")
    acc: list[float] = []
    prev = rig.plant.v.copy()

    def watch(q: np.ndarray, qd: np.ndarray, *_: object) -> None:
        acc.append(float(np.max(np.abs(qd - prev))) / rig.plant.dt)
        prev[:] = qd

    rig.watch = watch
    rig.finish(stop, 5)
    assert stop.success and stop.message == "stopped"
    assert not running.success and "StopMove" in running.message
    assert not queued.success and queued.message == "dropped by StopMove"
    assert float(np.max(np.abs(rig.plant.v))) < 0.02 * speed  # the reference is at rest
    rig.settle(0.2)
    assert float(np.max(np.abs(rig.plant.v))) < 1e-3  # and so is the robot
    assert max(acc) <= 1.1 * float(np.max(rig.ctl.limits.acceleration))
    assert rig.ctl.status == Status.IDLE


def test_collision_faults_holds_and_clear_error_recovers(rig: Rig) -> None:
    queued = [rig.goal("MoveJoint", target=left({0: d})) for d in (0.3, 0.0)]
    rig.run(100)
    rig.plant.push("LEFT_J2", 30.0)  # a hard knock on the shoulder
    rig.run(200, until=lambda: rig.ctl.status == Status.ERROR)
    assert rig.ctl.status == Status.ERROR
    assert "collision" in rig.ctl.error and "LEFT_J2" in rig.ctl.error
    assert rig.ctl.error_code[J["LEFT_J2"]] == 20
    assert all(m.done.is_set() and not m.success for m in queued)
    held = rig.plant.q.copy()
    rig.plant.release()
    rig.settle(0.5)
    assert np.max(np.abs(rig.plant.q - held)) < 0.02  # holds where the fault left it
    refused = rig.goal("MoveJoint", target=left({}))
    assert not refused.success and "Error" in refused.message
    assert rig.prop("ClearError")[1]
    assert rig.ctl.status == Status.IDLE and rig.ctl.error_code == [0] * 20
    assert rig.finish(rig.goal("MoveJoint", target=left({}))).success


@pytest.mark.slow
def test_joint_impedance_deflects_by_the_torque_over_the_stiffness(rig: Rig) -> None:
    assert rig.prop("SwitchRunMode", "1")[1]
    assert rig.ctl.mode == RunMode.JOINT_IMPEDANCE
    q0 = rig.plant.q.copy()
    tau = 5.0
    rig.plant.push("LEFT_J4", tau)
    rig.settle(1.5)
    k = DEFAULT_STIFFNESS[3]
    dq = rig.plant.q[J["LEFT_J4"]] - q0[J["LEFT_J4"]]
    assert dq == pytest.approx(tau / k, rel=0.1)  # K dq = tau_ext at rest
    assert rig.ctl.status != Status.ERROR  # pushing is the point here
    rig.plant.release()
    rig.settle(1.5)
    assert abs(rig.plant.q[J["LEFT_J4"]] - q0[J["LEFT_J4"]]) < 2e-3


@pytest.mark.slow
def test_drag_yields_and_stays_where_it_is_left(rig: Rig) -> None:
    assert rig.prop("EnableDrag", "1")[1]
    assert rig.ctl.mode == RunMode.DRAG
    j = J["LEFT_J1"]
    q0 = float(rig.plant.q[j])
    rig.plant.push("LEFT_J1", 1.0)
    rig.settle(0.5)
    rig.plant.release()
    rig.settle(2.0)  # the drag's damping takes the arm's momentum
    moved = float(rig.plant.q[j]) - q0
    assert moved > 0.05
    here = float(rig.plant.q[j])
    rig.settle(0.5)
    assert abs(float(rig.plant.q[j]) - here) < 5e-3  # gravity compensated: it stays
    m = rig.goal("MoveJoint", target=left({}))
    assert not m.success and "drag" in m.message
    assert rig.prop("EnableDrag", "0")[1]
    assert rig.finish(rig.goal("MoveJoint", target=left({}))).success


@pytest.mark.slow
def test_cartesian_impedance_holds_the_tool_and_springs_back(rig: Rig) -> None:
    rig.kin.forward(rig.plant.q)
    p0 = rig.kin.tool_se3("left").translation.copy()
    assert rig.prop("SwitchRunMode", "3")[1]
    assert rig.ctl.mode == RunMode.CART_IMPEDANCE
    rig.settle(0.5)

    def tool() -> np.ndarray:
        kin = rig.ctl.kin.clone()
        kin.forward(rig.plant.q)
        return kin.tool_se3("left").translation.copy()

    assert np.linalg.norm(tool() - p0) < 5e-3
    rig.plant.push("LEFT_J1", 4.0)
    rig.settle(0.5)
    pushed = float(np.linalg.norm(tool() - p0))
    assert pushed > 5e-3
    rig.plant.release()
    rig.settle(1.5)
    assert np.linalg.norm(tool() - p0) < 0.3 * pushed


def test_sleep_disables_the_motors_and_wake_holds(rig: Rig) -> None:
    seen: list[bool] = []
    rig.watch = lambda q, qd, tau, enabled: seen.append(enabled and bool(np.any(tau)))
    assert rig.prop("EnableSleep", "1")[1]
    seen.clear()
    q0 = rig.plant.q.copy()
    rig.settle(0.3)
    assert not any(seen)  # motors off: no torque
    assert np.array_equal(rig.plant.q, q0)  # the brakes hold
    m = rig.goal("MoveJoint", target=left({0: 0.1}))
    assert not m.success and "sleeps" in m.message
    assert rig.ctl.take_snapshot(*rig.plant.read()).run_mode == "Sleep"
    assert rig.prop("EnableSleep", "0")[1]
    rig.settle(0.3)
    assert np.max(np.abs(rig.plant.q - q0)) < 2e-3
    assert rig.finish(rig.goal("MoveJoint", target=left({0: 0.1}))).success


def test_a_property_takes_an_id_but_never_moves_the_motion_ids(rig: Rig) -> None:
    """Ruling 23: latest_queued/finished/errordrop describe move_robot goals only; ruling
    25: a refused property takes no id."""
    ms = [rig.goal("MoveJoint", target=left({0: d})) for d in (0.2, 0.0)]
    rig.run(50)
    before = rig.ctl.take_snapshot(*rig.plant.read())
    rid, ok, _ = rig.prop("SpeedRatio", "0.9")
    assert ok and rid == ms[-1].request_id + 1  # one counter (ruling 6)
    rid_bad, ok_bad, _ = rig.prop("TcpPrimary", "0, 0, 0.1, 1, 0, 0, 0")  # busy: refused
    assert not ok_bad and rid_bad == 0  # a refusal takes no id (ruling 25)
    rid_next, ok_next, _ = rig.prop("SpeedRatio", "0.8")
    assert ok_next and rid_next == rid + 1
    after = rig.ctl.take_snapshot(*rig.plant.read())
    for f in ("latest_queued_id", "latest_finished_id", "latest_errordrop_id"):
        assert getattr(after, f) == getattr(before, f), f
    rig.finish(ms[-1], 20)
    assert rig.ctl.take_snapshot(*rig.plant.read()).latest_finished_id == ms[-1].request_id


def test_after_stop_move_the_errordrop_id_is_the_last_motion_dropped(rig: Rig) -> None:
    ms = [rig.goal("MoveJoint", target=left({0: d})) for d in (0.8, 0.0, 0.3)]
    rig.run(200)
    assert ms[0].state == "running"
    rig.finish(rig.goal("StopMove"), 5)
    assert all(not m.success for m in ms)
    s = rig.ctl.take_snapshot(*rig.plant.read())
    assert s.latest_errordrop_id == ms[-1].request_id


def test_leaving_drag_or_sleep_returns_to_the_mode_before(rig: Rig) -> None:
    """Issue 10.5: EnableDrag/EnableSleep "0" go back to where the robot was."""
    assert rig.prop("SwitchRunMode", "1")[1]
    assert rig.ctl.mode == RunMode.JOINT_IMPEDANCE
    assert rig.prop("EnableDrag", "1")[1] and rig.ctl.mode == RunMode.DRAG
    assert rig.prop("EnableDrag", "0")[1]
    assert rig.ctl.mode == RunMode.JOINT_IMPEDANCE
    assert rig.prop("EnableSleep", "1")[1] and rig.ctl.mode == RunMode.SLEEP
    assert rig.prop("EnableSleep", "0")[1]
    assert rig.ctl.mode == RunMode.JOINT_IMPEDANCE
    # leaving a mode the robot is not in changes nothing
    _, ok, msg = rig.prop("EnableDrag", "0")
    assert ok and "unchanged" in msg and rig.ctl.mode == RunMode.JOINT_IMPEDANCE


def test_a_sleeping_robot_refuses_a_mode_switch(rig: Rig) -> None:
    assert rig.prop("EnableSleep", "1")[1] and rig.ctl.mode == RunMode.SLEEP
    for name, value in (("SwitchRunMode", "1"), ("SwitchRunMode", "0"), ("EnableDrag", "1")):
        _, ok, msg = rig.prop(name, value)
        assert not ok and msg.startswith("value: ") and "EnableSleep" in msg, (name, msg)
        assert rig.ctl.mode == RunMode.SLEEP
    assert rig.prop("EnableSleep", "0")[1] and rig.ctl.mode == RunMode.POSITION


def test_a_line_beyond_the_arms_reach_says_out_of_reach(rig: Rig) -> None:
    """Issue 10.7: 'out of reach' for a target beyond the workspace, not singular/flip."""
    pose = rig.kin.ee_pose(rig.plant.q.copy())[:7]
    for dx in (0.5, 1.0, 3.0):  # from just past full stretch to far away
        target = [pose[0] + dx, *pose[1:]]
        m = rig.goal("MoveLine", target=target)
        assert m.done.is_set() and not m.success
        assert "out of reach" in m.message, m.message
        assert "singular" not in m.message and "flip" not in m.message
        assert "from the shoulder" in m.message
    near = [pose[0] + 0.05, *pose[1:]]
    assert rig.finish(rig.goal("MoveLine", target=near)).success
