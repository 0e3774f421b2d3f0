"""Localization says when it is behind or lost (issue 23, item 8): a starved or misled
estimator must not publish a confident wrong pose, and navigation must not drive on it.

The health's rules on their own, then the estimators on the synthetic world's scans
(``navstack_world``), then through a gateway on the simulator: a wrong relocalization is
found lost on ``_gateway/events`` and a goal is refused; the estimators' process stopped
(SIGSTOP, as a starved machine would) is said to be behind, and ok once it runs again.
"""

from __future__ import annotations

import math
import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from backends.navstack.engine import JUDGED_SCANS, Engine
from backends.navstack.localization_health import (
    HealthParams,
    HealthParamsError,
    LocalizationHealth,
)
from backends.navstack.se2 import compose
from backends.sim import SimBackend
from gateway.client import Robot, connect
from gateway.server import Gateway
from schemas import Event

from .conftest import free_port, locator, wait_until
from .navstack_world import reference_map, scan_at

FRAMES = ("laser_forward_link", "laser_back_link")


@pytest.mark.parametrize(
    ("kwargs", "rule"),
    [
        ({"match_d": 0.0}, "match_d must be > 0"),
        ({"smoothing": 0.0}, "smoothing must be in"),
        ({"lost_below": 0.6, "ok_above": 0.5}, "lost_below < ok_above"),
        ({"behind_s": -1.0}, "behind_s must be > 0"),
    ],
)
def test_the_parameters_are_checked(kwargs: dict[str, float], rule: str) -> None:
    with pytest.raises(HealthParamsError, match=rule):
        HealthParams(**kwargs)


def test_lost_below_ok_above_with_hysteresis_and_behind_by_age() -> None:
    h = LocalizationHealth(HealthParams(smoothing=0.5, lost_below=0.35, ok_above=0.55))
    h.restart(0.0)
    assert h.state == "ok"
    for t, match in enumerate([0.1, 0.1, 0.1], start=1):
        h.on_odom(t * 0.1)
        h.on_scan(t * 0.1, match)
    assert h.state == "lost" and "lost below 35%" in h.reason()
    h.on_scan(0.4, 0.5)  # the average climbs past lost_below, not past ok_above
    assert h.match > 0.35 and h.state == "lost"
    for i in range(4):
        h.on_scan(0.5 + 0.1 * i, 0.9)
    assert h.state == "ok"
    h.on_scan(1.0, None)  # taken, not weighed (the base stood still)
    h.on_odom(2.5)
    assert h.state == "behind" and "1.5 s of robot time" in h.reason()
    h.restart(2.5)
    assert h.state == "ok" and h.match == 1.0


def _localized(pose: Any, given: Any) -> Engine:
    """An engine localizing on the synthetic world, told the robot is at ``given``
    while the scans are taken at ``pose``; standing still, JUDGED_SCANS + 5 scans."""
    eng = Engine()
    eng.on_odom(0.0, (0.0, 0.0, 0.0))
    eng.localize(reference_map(), given, np.diag([0.0025, 0.0025, 0.0025]))
    for i in range(JUDGED_SCANS + 5):
        t = 0.05 * (i + 1)
        eng.on_odom(t, (0.0, 0.0, 0.0))
        eng.on_scan(scan_at(pose, FRAMES[i % 2], t))
    return eng


def test_a_wrong_pose_given_at_rest_is_found_lost() -> None:
    true = (0.5, 0.2, 0.1)
    right = _localized(true, true)
    assert right.health.state == "ok" and right.health.match > 0.8, right.health.reason()
    wrong = _localized(true, compose(true, (0.6, 0.4, 0.3)))
    assert wrong.health.state == "lost", wrong.health.reason()
    assert wrong.health.match < 0.4


# --- through a gateway on the simulator ------------------------------------------------


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Gateway, Robot]]:
    port = free_port()
    b = SimBackend(speed=0.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path_factory.mktemp("health"))
    try:
        with connect(locator(port), timeout=30) as robot:
            st = robot.next("/supervisor/system_status", timeout=30)
            assert st.current_mode.mode_name == "AUTONOMOUS"  # localizing on 'room'
            assert wait_until(lambda: robot.next("/feedback/chassis_pose", timeout=10), 30)
            yield b, gw, robot
    finally:
        gw.close()


class Events:
    def __init__(self, robot: Robot) -> None:
        self.got: list[Event] = []
        self.lock = threading.Lock()
        self.sub = robot.events(self._on)

    def _on(self, e: Event) -> None:
        with self.lock:
            self.got.append(e)

    def codes(self) -> list[str]:
        with self.lock:
            return [e.code for e in self.got if e.source == "/feedback/chassis_pose"]

    def message(self, code: str) -> str:
        with self.lock:
            return next(e.message for e in self.got if e.code == code)


def _relocalize(robot: Robot, x: float, y: float, yaw: float) -> None:
    cov = [0.0] * 36
    cov[0] = cov[7] = 0.0025
    cov[35] = 0.003
    r = robot.call(
        "/localization_node/relocalization",
        {
            "pose": {
                "pose": {
                    "position": {"x": x, "y": y},
                    "orientation": {"z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
                },
                "covariance": cov,
            }
        },
    )
    assert r.success, r.message


@pytest.mark.slow
def test_a_wrong_relocalization_is_lost_and_no_goal_drives_on_it(
    sim: tuple[SimBackend, Gateway, Robot],
) -> None:
    b, _, robot = sim
    ev = Events(robot)
    try:
        x, y, yaw = b.periphery.true_pose()
        _relocalize(robot, x + 0.7, y - 0.5, yaw + 0.6)  # 0.86 m and 34 degrees off
        sim_until_code(b, ev, "localization_lost")
        assert "of the lidar beams match the map" in ev.message("localization_lost")
        goal = {
            "header": {"frame_id": "map"},
            "pose": {"position": {"x": 0.5, "y": 0.5}, "orientation": {"w": 1.0}},
        }
        robot.publish("/control/nav2_pose", goal)
        assert wait_until(
            lambda: any(
                e.code in ("goal_failed", "not_ready") and "localization is lost" in e.message
                for e in list(ev.got)
            ),
            timeout=30,
        ), [(e.code, e.message) for e in ev.got]
        # the user's word on the true pose: ok again
        _relocalize(robot, x, y, yaw)
        sim_until_code(b, ev, "localization_ok")
    finally:
        ev.sub.close()


def sim_until_code(b: SimBackend, ev: Events, code: str, seconds: float = 20.0) -> None:
    t_end = b.robot.time + seconds
    assert wait_until(lambda: code in ev.codes() or b.robot.time > t_end, timeout=120)
    assert code in ev.codes(), ev.codes()


@pytest.mark.slow
def test_a_stopped_estimator_is_behind_then_ok(sim: tuple[SimBackend, Gateway, Robot]) -> None:
    b, gw, robot = sim
    stack = next(p for p in gw.providers if type(p).__name__ == "NavStack")
    pid = stack.engine.pid  # the estimators' process this test's gateway started
    ev = Events(robot)
    try:
        os.kill(pid, signal.SIGSTOP)
        try:
            sim_until_code(b, ev, "localization_behind", seconds=5.0)
        finally:
            os.kill(pid, signal.SIGCONT)
        assert "no estimate for" in ev.message("localization_behind")
        sim_until_code(b, ev, "localization_ok", seconds=10.0)
    finally:
        ev.sub.close()
