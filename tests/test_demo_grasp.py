"""Demonstrations in the simulator and a policy in ACT mode, end to end: ``rgw demo
script grasp`` records 10 scripted grasps (the box moved each time through
``_sim/place_box``), then ``rgw act run`` replays episode 3 as a policy, through the
joint stream, and the box is grasped and lifted again. Both commands run as a user
runs them, against a simulator in this process, whose physics say where the box is."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from backends.sim import SimBackend
from gateway.client import Robot, ServiceError, connect
from gateway.demo.grasp import HOME_Q, RIGHT, box_pose, place_box
from gateway.server import Gateway
from gateway.transport.keys import key_of
from schemas.protocol import SimReply

from .conftest import ROOT, free_port, locator
from .sim_helpers import recording, sim_wait

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def grasp(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot]]:
    # real time: the scripts pace themselves by the robot's clock and stream at 30 Hz;
    # the stream's watchdog is 1 s rather than 0.2 s: on the shared 2-core machine, with
    # the suite running beside it (load 17), a client here was late by more than 0.5 s
    # (the script then tries the episode again; rgw act run stops, as it should)
    port = free_port()
    b = SimBackend(
        scene="grasp", end_effector="grippers", speed=1.0, navigation=False, stream_watchdog=1.0
    )
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path_factory.mktemp("grasp"))
    try:
        with connect(locator(port), timeout=20) as robot:
            LOCATOR[robot] = locator(port)
            yield b, robot
    finally:
        gw.close()


LOCATOR: dict[Robot, str] = {}


def rgw(robot: Robot, *args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args, "-e", LOCATOR[robot]],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def box_z(b: SimBackend) -> float:
    return float(b.robot.data.xpos[b.robot.model.body("grasp_box").id][2])


def test_place_box_moves_the_box_and_checks_the_place(grasp: tuple[SimBackend, Robot]) -> None:
    b, robot = grasp
    place_box(robot, box_pose(0, 7))
    sim_wait(b, 0.3)
    box = box_pose(0, 7)
    x, y, z = b.grasp_box.pose()
    assert (x, y) == pytest.approx((box.x, box.y), abs=2e-3)
    assert z == pytest.approx(0.90, abs=3e-3)  # resting on its stand, moved with it
    key = key_of("_sim/place_box", robot.node.namespace)
    with pytest.raises(ServiceError) as far:
        robot.node.query(key, SimReply, {"x": 0.5, "y": -0.25}, 5.0)
    assert far.value.code == "out_of_range" and far.value.field == "x"
    sim_wait(b, 0.2)
    assert b.grasp_box.pose()[:2] == pytest.approx((box.x, box.y), abs=2e-3)  # unchanged


@pytest.mark.timeout(900)
def test_scripted_demos_then_a_replay_policy_regrasps(
    grasp: tuple[SimBackend, Robot], tmp_path: Path
) -> None:
    b, robot = grasp
    out = tmp_path / "grasp-demos"
    z_demo: list[float] = []
    with recording(b, lambda r: float(r.data.xpos[r.model.body("grasp_box").id][2])) as rec:
        done = rgw(robot, "demo", "script", "grasp", str(out), "--episodes", "10")
        z_demo = list(rec.samples)
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("frames, kept") == 10, done.stderr
    info = json.loads((out / "meta/info.json").read_text())
    assert info["total_episodes"] == 10 and info["fps"] == 30
    assert max(z_demo) - 0.90 > 0.07  # the script lifts the box (9 cm)
    eps = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["length"] for e in eps] == [eps[0]["length"]] * 10

    # outside ACT mode the policy is refused, and nothing moves
    q0 = np.array(robot.next("/feedback/joint").position)
    refused = rgw(robot, "act", "run", "--policy", str(out), "--episode", "3")
    assert refused.returncode == 4 and "ACT system mode" in refused.stderr, refused.stderr
    assert np.abs(np.array(robot.next("/feedback/joint").position) - q0).max() < 1e-3

    res = robot.action("/supervisor/change_system_mode", {"target_mode": {"mode": 4}}, timeout=30)
    assert res.result.success, res.result
    # episode 3's scene again: the box where it was, the arm home, the gripper open
    robot.right_gripper.open().wait(30)
    robot.right_arm.move_joint(HOME_Q[RIGHT]).result(60)
    place_box(robot, box_pose(0, 3))
    sim_wait(b, 0.3)
    z0 = box_z(b)
    with recording(b, lambda r: float(r.data.xpos[r.model.body("grasp_box").id][2])) as rec:
        ran = rgw(robot, "act", "run", "--policy", str(out), "--episode", "3")
        zs: list[Any] = list(rec.samples)
    assert ran.returncode == 0, ran.stderr
    assert f"{eps[3]['length']} frames" in ran.stderr and "actions ran out" in ran.stderr
    assert max(zs) - z0 >= 0.05, (z0, max(zs))  # lifted again by the replayed actions
