"""The examples and the README's SDK snippet, unchanged, against the gateway in front of
the stand-in robot (``rgw serve --backend ros2`` on ``rgw sim --names plain`` and
``rgw ros2-bridge``): what runs against ``rgw sim`` runs against the robot."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from .conftest import ROOT
from .standin import StandIn
from .test_examples import run

DOMAIN = 101 + (os.getpid() + 75) % 100


@pytest.fixture(scope="module")
def standin(tmp_path_factory: pytest.TempPathFactory, ros2_interfaces: Path) -> Iterator[StandIn]:
    st = StandIn(
        tmp_path_factory.mktemp("examples_standin"), DOMAIN, "--speed", "2", "--no-cameras"
    )
    try:
        st.start()
        yield st
    finally:
        st.stop()


@pytest.mark.parametrize(
    ("script", "args", "says"),
    [
        ("joints.py", (), "NECK1 reached 0.500 rad"),
        ("wholebody.py", (), "MoveJoint Torso: MoveRobot_Result(success=True"),
        ("supervisor.py", ("4",), ""),
        ("typed_client.py", (), "20 joints, first ANKLE"),
        ("base.py", (), ""),  # hands, the base, odometry, IMU, lidars (section 3-5)
    ],
)
def test_an_example_runs_unchanged(
    standin: StandIn, script: str, args: tuple[str, ...], says: str
) -> None:
    out = run(script, standin.front_locator, *args)
    assert says in out


def test_the_readme_sdk_snippet_runs_unchanged(standin: StandIn) -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```python\n(from gateway.client import connect.*?)```", text, re.S)
    assert block is not None
    code = block.group(1).replace("tcp/127.0.0.1:7447", standin.front_locator)
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert "success=True" in out.stdout


def test_rgw_echo_once_gets_a_topic_nobody_read_before(standin: StandIn) -> None:
    """The front gateway takes a topic from ROS only while something reads it: the
    first message of one nobody read waits for the new subscription's DDS match, and
    ``rgw echo --once`` still prints it (its ``--timeout`` is per message)."""
    echo = ["echo", "--once", "--jsonl", "--timeout", "30", "--connect", standin.front_locator]
    out = subprocess.run(
        [sys.executable, "-m", "cli.main", *echo, "/laser_scan/rear"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    scan = json.loads(out.stdout.splitlines()[0])
    assert scan["header"]["frame_id"] and len(scan["ranges"]) > 0, scan
