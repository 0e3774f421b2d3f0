"""The opt-in dead-man: ``connect(..., stop_on_loss=True)``.

A client process drives the base (cmd_vel at 20 Hz) and starts a long left-arm
MoveJoint, and is killed with SIGKILL. With the flag the whole robot comes to a
standstill within 1 s of the robot's clock: the arm too, which the base's 0.5 s cmd_vel
watchdog never stops; without it the arm motion goes on to its target.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backends.sim import SimBackend
from gateway.client import Robot, connect
from gateway.server import Gateway
from schemas import Event

from .conftest import free_port, locator, wait_until
from .sim_helpers import NavWatch, Recorder, prop, recording, sim_until

ROOT = Path(__file__).resolve().parent.parent
CLIENT = ROOT / "tests" / "deadman_client.py"
LEFT = slice(7, 14)  # the left arm's joints in JOINT_NAMES
ARM_REST = 0.02  # rad/s
BASE_REST = 0.02  # m/s
Sample = tuple[float, float, float]  # robot time, arm rad/s, wheels m/s


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[tuple[SimBackend, Robot, str]]:
    port = free_port()
    b = SimBackend(speed=1.0, navigation=False)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path)
    try:
        with connect(locator(port), timeout=20) as robot:
            # slow, so that the arm motion lasts seconds: a long trajectory
            assert prop(robot, "SpeedRatio", "0.15").success
            yield b, robot, locator(port)
    finally:
        gw.close()


def sample(plant: Any, b: SimBackend) -> Sample:
    """(robot time, the left arm's fastest joint rad/s, the fastest wheel m/s)."""
    _, _, qd, _ = plant.read()
    return (
        plant.time,
        float(np.abs(qd[LEFT]).max()),
        float(np.abs(b.periphery.base.measured()[1]).max()),
    )


def start_client(where: str, flag: bool) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen(
        [sys.executable, str(CLIENT), where, "1" if flag else "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    assert p.stdout is not None
    line = p.stdout.readline()
    if line.strip() != "moving":
        p.kill()
        raise AssertionError(f"the client did not start: {line}{p.stdout.read()}")
    return p


def kill(p: subprocess.Popen[str]) -> None:
    os.kill(p.pid, signal.SIGKILL)  # only the process this test started
    p.wait(timeout=10)
    assert p.stdout is not None
    p.stdout.close()


def rest_from(samples: list[Sample], t0: float, still: Callable[[Sample], bool]) -> float | None:
    """The robot time after ``t0`` from which ``still(sample)`` holds to the end."""
    rest = None
    for s in samples:
        if s[0] < t0:
            continue
        if not still(s):
            rest = None
        elif rest is None:
            rest = s[0]
    return rest


def arm_moving(b: SimBackend, rec: Recorder) -> None:
    """Wait until the client's arm motion shows in the recording (over 0.1 rad/s)."""
    assert sim_until(b, lambda: bool(rec.samples) and rec.samples[-1][1] > 0.1, 5.0), rec.samples[
        -1:
    ]


def at_rest(s: Sample) -> bool:
    return s[1] < ARM_REST and s[2] < BASE_REST


@pytest.mark.slow
def test_a_killed_stop_on_loss_client_brings_the_robot_to_a_standstill(
    rig: tuple[SimBackend, Robot, str],
) -> None:
    b, robot, where = rig
    events: list[Event] = []
    robot.events(events.append)
    with recording(b, lambda plant: sample(plant, b)) as rec:
        client = start_client(where, True)
        try:
            # the arm and the base are moving
            arm_moving(b, rec)
            assert sim_until(b, lambda: rec.samples[-1][2] > 0.2, 5.0), rec.samples[-1:]
            motion = b.controller.goals.active
            assert motion is not None and not motion.done.is_set()
        finally:
            kill(client)
        t_kill = b.robot.time
        sim_until(b, lambda: False, 1.5)
    rest = rest_from(rec.samples, t_kill, at_rest)
    assert rest is not None, rec.samples[-5:]
    # within 1 s; the base's watchdog alone would need 0.5 s + 0.375 s and never stop
    # the arm
    assert rest - t_kill < 1.0, (rest - t_kill, rec.samples[-5:])
    print(f"standstill {rest - t_kill:.3f} s of robot time after SIGKILL")
    # the motion ended (not done), and the state topic says which
    assert motion.done.is_set() and not motion.success
    assert "stop_on_loss" in motion.message
    assert wait_until(lambda: robot.state.errordrop_id == motion.request_id, 3.0), robot.state
    st = robot.state
    assert st.status != "Error" and np.abs(st.dq[LEFT]).max() < ARM_REST, st
    assert wait_until(lambda: any(e.code == "client_lost" for e in events), 3.0), events
    ev = next(e for e in events if e.code == "client_lost")
    assert ev.source.endswith("/stop_on_loss") and ev.level == "warning"
    # the robot is not in a fault: another client drives it again at once
    robot.base.drive(0.2)
    assert sim_until(b, lambda: rec_speed(b) > 0.05, 2.0)


def rec_speed(b: SimBackend) -> float:
    return float(np.abs(b.periphery.base.measured()[1]).max())


@pytest.mark.slow
def test_a_killed_client_without_the_flag_changes_nothing(
    rig: tuple[SimBackend, Robot, str],
) -> None:
    b, robot, where = rig
    events: list[Event] = []
    robot.events(events.append)
    with recording(b, lambda plant: sample(plant, b)) as rec:
        client = start_client(where, False)
        try:
            arm_moving(b, rec)
            motion = b.controller.goals.active
            assert motion is not None
        finally:
            kill(client)
        t_kill = b.robot.time
        sim_until(b, lambda: False, 1.2)
    # the arm motion goes on (the base stops on its own watchdog, as before)
    assert b.controller.goals.active is motion and not motion.done.is_set()
    late = [arm for t, arm, _ in rec.samples if t > t_kill + 1.0]
    assert late and max(late) > 0.1, late[-5:]
    assert not any(e.code == "client_lost" for e in events)


@pytest.mark.slow
def test_a_vanished_stop_on_loss_client_cancels_its_navigation(tmp_path: Path) -> None:
    """A navigation goal (nav2_pose) drives the base on its own: the dead-man cancels
    it too, and the base comes to rest."""
    from .test_nav_goals import send_goal, wait_state

    port = free_port()
    b = SimBackend(speed=0.0, navigation=True)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path)
    try:
        with connect(locator(port), timeout=20) as robot:
            w = NavWatch(robot)
            assert sim_until(b, lambda: bool(w.truth), 5.0)
            with connect(locator(port), timeout=20, stop_on_loss=True) as driver:
                send_goal(driver, 1.5, -0.5, math.pi, sec=40)
                wait_state(w, 40, {"driving"}, timeout=20)
                assert sim_until(b, lambda: rec_speed(b) > 0.1, 3.0)
            # the driver is gone (a clean close undeclares its token too)
            s = wait_state(w, 40, {"canceled", "failed", "reached"}, timeout=10)
            assert s.state == "canceled" and "stop_on_loss" in s.reason, s
            assert sim_until(b, lambda: rec_speed(b) < BASE_REST, 1.0)
            assert wait_until(lambda: any(e.code == "client_lost" for e in w.events), 3.0)
            w.close()
    finally:
        gw.close()


def test_the_hands_stop_too_and_a_clean_close_counts(
    rig: tuple[SimBackend, Robot, str],
) -> None:
    """A hand in velocity mode keeps closing on its own; the dead-man stops it where it
    is. Closing the client undeclares its token as a death would."""
    b, _robot, where = rig
    hand = b.periphery.hands["left"]
    with connect(where, timeout=20, stop_on_loss=True) as driver:
        driver.left_hand.set([10.0] * 6, mode="velocity")  # 0.2 rad/s: seconds to close
        assert sim_until(b, lambda: float(np.abs(hand.velocity).max()) > 0, 2.0)
        q0 = hand.d.qpos[hand.q].copy()
        assert sim_until(b, lambda: float(np.abs(hand.d.qpos[hand.q] - q0).max()) > 0.02, 2.0)
    assert sim_until(b, lambda: not hand.velocity.any(), 1.0)
    t_stop = hand.target.copy()
    sim_until(b, lambda: False, 0.5)
    assert np.array_equal(hand.target, t_stop)  # the target no longer moves
