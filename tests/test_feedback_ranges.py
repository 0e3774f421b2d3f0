"""Every published field stays in its documented range while the robot is driven hard:
the base at full twist (its wheels saturate and the twist is scaled as a whole, so the
path keeps its shape), the modules at full speed, hand joints at full velocity both
ways, the gripper open and closed."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest

from backends.sim import SimBackend
from gateway.client import Robot
from schemas import HAND_JOINTS

from .sim_helpers import sim_gateway, sim_wait

TOPICS = (
    "/feedback/omni_chassis_motors",
    "/feedback/odom",
    "/feedback/hand/left",
    "/feedback/gripper/right",
)


@pytest.fixture(scope="module")
def hard(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    yield from sim_gateway(
        tmp_path_factory.mktemp("ranges"), speed=0, end_effector="left=hand,right=gripper"
    )


def within(name: str, values: list[float], lo: float, hi: float) -> None:
    bad = [v for v in values if not lo <= v <= hi]
    assert not bad, f"{name}: {bad[:5]} outside [{lo}, {hi}]"


def drive(b: SimBackend, robot: Robot, seconds: float, name: str, msg: dict[str, Any]) -> None:
    t_end = b.robot.time + seconds
    while b.robot.time < t_end:
        robot.publish(name, msg)
        sim_wait(b, 0.1)


def test_feedback_stays_in_range_when_driven_hard(hard: tuple[SimBackend, Robot]) -> None:
    b, robot = hard
    seen: dict[str, list[Any]] = {t: [] for t in TOPICS}
    subs = [robot.subscribe(t, seen[t].append, keep=10) for t in TOPICS]
    try:
        # full twist both ways, round a 1 m circle and back (clear of the furniture)
        for vx, wz in ((1.0, 1.0), (-1.0, -1.0)):
            drive(b, robot, 2.0, "/control/cmd_vel", {"linear": {"x": vx}, "angular": {"z": wz}})
            # the twist kept its shape: turning as much as it drives, at the wheels' limit
            odom = seen["/feedback/odom"][-1].twist.twist
            assert odom.linear.x == pytest.approx(odom.angular.z, rel=0.1), (
                odom,
                b.controller.error,
            )
            assert 0.5 < abs(odom.linear.x) < 1.0
            assert max(abs(v) for v in seen["/feedback/omni_chassis_motors"][-1].speed) > 0.9
            # come to rest before turning back: a full reversal at once shakes the torso
            # past the collision threshold (the fixed-base model sees the base's
            # acceleration as an external torque on ANKLE)
            drive(b, robot, 2.0, "/control/cmd_vel", {})
        assert b.controller.status != "Error", b.controller.error
        # the hands and the gripper before the spin below: a spin at full wheel speed
        # may shake the torso into a protective stop, which holds them too (issue 22)
        for v in (100, -100, 100):
            robot.publish(
                "/control/hand/left", {"name": list(HAND_JOINTS), "mode": 1, "value": [v] * 6}
            )
            sim_wait(b, 1.0)
        for p in (100, 0):
            robot.publish("/control/gripper/right", {"position": [p]})
            sim_wait(b, 1.0)
        full = {"position": [math.pi / 2, -math.pi / 2, 0.0, 0.0], "speed": [1.0, -1.0, 1, -1]}
        drive(b, robot, 1.5, "/control/omni_chassis", full)
    finally:
        for s in subs:
            s.close()
    for topic in TOPICS:
        assert len(seen[topic]) > 10, topic
    for m in seen["/feedback/omni_chassis_motors"]:
        within("omni position", m.position, -math.pi / 2, math.pi / 2)
        within("omni speed", m.speed, -1.0, 1.0)
    for m in seen["/feedback/odom"]:
        within("odom linear.x", [m.twist.twist.linear.x], -1.0, 1.0)
        within("odom angular.z", [m.twist.twist.angular.z], -1.0, 1.0)
    for m in seen["/feedback/hand/left"]:
        for f in ("position", "velocity", "current"):
            within(f"hand {f}", getattr(m, f), 0.0, 100.0)
        within("hand state", m.state, 0, 3)
    assert max(max(m.velocity) for m in seen["/feedback/hand/left"]) > 50  # it did move fast
    for m in seen["/feedback/gripper/right"]:
        within("gripper position", m.position, 0.0, 100.0)
        within("gripper state", m.state, 0, 3)
