"""The examples run as a user runs them, against a gateway in another process."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from schemas import CONTRACT_VERSION

from .conftest import ROOT, GatewayProcess, free_port


def run(script: str, *args: str) -> str:
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.slow
def test_plain_zenoh(tmp_path: Path) -> None:
    gp = GatewayProcess(free_port(), tmp_path)  # publishes MessagePack, as `rgw sim` does
    try:
        gp.wait_ready()
        out = run("plain_zenoh.py", gp.locator)
    finally:
        gp.stop()
    assert f"contract {CONTRACT_VERSION}" in out and "publishes application/msgpack" in out
    assert "set_map_name('../../etc') -> err" in out and "'field': 'map_name'" in out
    assert "send_goal -> accepted=True" in out
    assert "feedback 100.0 % in MAPPING" in out
    assert "result: status 4" in out


@pytest.mark.slow  # starts a gateway
def test_plain_zenoh_without_msgpack(tmp_path: Path) -> None:
    # the base install (`pip install -e .`) has no msgpack: the example runs in JSON
    # (it failed with ModuleNotFoundError before); msgpack made unimportable here
    gp = GatewayProcess(free_port(), tmp_path)
    code = (
        "import runpy, sys; sys.modules['msgpack'] = None; "
        "sys.argv = sys.argv[1:]; runpy.run_path(sys.argv[0], run_name='__main__')"
    )
    try:
        gp.wait_ready()
        out = subprocess.run(
            [sys.executable, "-c", code, str(ROOT / "examples" / "plain_zenoh.py"), gp.locator],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        gp.stop()
    assert out.returncode == 0, out.stderr
    assert "set_map_name('../../etc') -> err" in out.stdout
    assert "feedback in MessagePack, not decoded (pip install msgpack)" in out.stdout
    assert "result: status 4" in out.stdout


def test_supervisor(gateway_process: GatewayProcess) -> None:
    out = run("supervisor.py", gateway_process.locator, "4")
    assert "current mode: STANDBY" in out
    assert "switching to ACT" in out and "result: switched to ACT" in out
    assert out.strip().endswith("current mode: ACT")


def test_asyncio_client(gateway_process: GatewayProcess) -> None:
    out = run("asyncio_client.py", gateway_process.locator)
    assert "get_map_list refused: [unavailable]" in out
    assert "switch: switched to AUTONOMOUS" in out
    assert "status: AUTONOMOUS" in out


@pytest.fixture(scope="module")
def sim_process(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GatewayProcess]:
    """``rgw sim`` in a subprocess, as a user starts it (twice real time; no example
    watches a camera, so no renderer)."""
    gp = GatewayProcess(
        free_port(), tmp_path_factory.mktemp("sim"), "--speed", "2", "--no-cameras", command="sim"
    )
    try:
        gp.wait_ready(timeout=60)
        yield gp
    finally:
        gp.stop()


def test_joints(sim_process: GatewayProcess) -> None:
    out = run("joints.py", sim_process.locator)
    assert "LEFT_J4" in out and "NECK1 reached 0.500 rad" in out
    assert "refused: [unknown_name] name[0]: unknown joint 'ELBOW'" in out


def test_typed_client(sim_process: GatewayProcess) -> None:
    out = run("typed_client.py", sim_process.locator)
    assert "SpeedRatio 1: success True" in out and "20 joints, first ANKLE" in out
    assert "maps: room" in out and "odometry in odom" in out


def test_wholebody(sim_process: GatewayProcess) -> None:
    out = run("wholebody.py", sim_process.locator)
    assert "SpeedRatio 0.5: request" in out
    assert "MoveJoint Torso: MoveRobot_Result(success=True" in out
    assert "MoveLine Primary 5 cm forward and up: MoveRobot_Result(success=True" in out
    assert "MoveLine out of reach: success=False: target:" in out
    assert "streamed 200 frames" in out
    assert "StopMove: stopped" in out


def test_base(sim_process: GatewayProcess) -> None:
    out = run("base.py", sim_process.locator)
    m = re.search(r"left hand: index (\d+) %, middle (\d+) %", out)
    assert m is not None and min(int(m.group(1)), int(m.group(2))) >= 78  # 80 % asked
    wall = re.search(r"front lidar: wall ([\d.]+) m ahead", out)
    assert wall is not None and 4.0 < float(wall.group(1)) < 4.8  # the front wall
    assert "frame laser_forward_link" in out
    imu = re.search(r"IMU at rest: ([\d.]+) m/s", out)
    assert imu is not None and abs(float(imu.group(1)) - 9.81) < 0.15
    assert "frame odom -> base_footprint" in out
    assert "the watchdog stopped the base" in out
    status = re.search(r"robot status: (\w+)", out)
    assert status is not None and status.group(1) != "Error"  # the arc misses the furniture


# After test_base: the README's snippet drives the base, and base.py's figures (the
# wall ahead, the odometry) are those of a robot still at its start pose.
def test_readme_sdk_snippet(sim_process: GatewayProcess) -> None:
    """The README's SDK example works as written (on the test's port)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```python\n(from gateway.client import connect.*?)```", text, re.S)
    assert block is not None
    code = block.group(1).replace("tcp/127.0.0.1:7447", sim_process.locator)
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert "success=True" in out.stdout


# Last: it leaves the base wherever the arcs took it.
def test_base_from_wherever_it_stands(sim_process: GatewayProcess) -> None:
    """examples/base.py run again and again (so not from its start pose) drives only
    while the front lidar sees room, and never ends in a protective stop with exit 0 (a
    third run met the furniture, status Error, exit 0)."""
    for _ in range(4):
        out = subprocess.run(
            [sys.executable, str(ROOT / "examples" / "base.py"), sim_process.locator],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        status = re.search(r"robot status: (\w+)", out.stdout)
        assert status is not None, out.stdout + out.stderr
        if status.group(1) == "Error":
            assert out.returncode != 0, out.stdout
        assert out.returncode == 0 and status.group(1) != "Error", out.stdout + out.stderr
