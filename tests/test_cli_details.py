"""``rgw`` as a new user meets it (issue 26): every outcome told, nothing that hangs,
against one ``rgw sim`` for the module (hands fitted, no cameras)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from cli import exitcodes

from .conftest import GatewayProcess, free_port
from .test_cli import rgw


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, ...]]:
    gp = GatewayProcess(free_port(), tmp_path_factory.mktemp("sim"), "--no-cameras", command="sim")
    try:
        gp.wait_ready(timeout=90)
        yield ("--connect", gp.locator)
    finally:
        gp.stop()


# --- pub: a refusal is an exit status, not a silent publish -------------------------------


def test_pub_to_the_tool_this_robot_lacks(sim: tuple[str, ...]) -> None:
    info = rgw("info", "--json", *sim)
    eps = {e["plain_name"]: e["available"] for e in json.loads(info.stdout)["endpoints"]}
    # hands fitted: the grippers' topics are listed unavailable (they said available)
    assert eps["/control/gripper/left"] is False and eps["/feedback/gripper/right"] is False
    assert eps["/control/hand/left"] is True
    out = rgw("pub", "/control/gripper/left", "{position: [50]}", *sim)
    assert out.returncode == exitcodes.UNAVAILABLE, out.stdout + out.stderr
    assert "/control/gripper/left" in out.stderr and "not available" in out.stderr


def test_pub_that_the_gateway_accepts_exits_zero(sim: tuple[str, ...]) -> None:
    out = rgw("pub", "/control/joint_position", "{name: [NECK1], position: [0.0]}", *sim)
    assert out.returncode == exitcodes.OK, out.stderr
    assert out.stderr == ""


def test_pub_refused_by_a_read_only_gateway(tmp_path: Path) -> None:
    # the gateway serves the topic but refuses every command: its _gateway/events record
    # is the only answer a topic has, and `rgw pub` waits a moment for it
    gp = GatewayProcess(free_port(), tmp_path, "--backend", "pinocchio", "--read-only")
    try:
        gp.wait_ready(timeout=90)
        out = rgw(
            "pub",
            "/control/joint_position",
            "{name: [NECK1], position: [0.1]}",
            "--connect",
            gp.locator,
            "--check",
            "10",  # a loaded machine: the refusal comes when it comes (then at once)
        )
        assert out.returncode == exitcodes.REJECTED, out.stdout + out.stderr
        assert "the gateway refused the message" in out.stderr and "[read_only]" in out.stderr
        assert out.stderr.count("refused") == 1
    finally:
        gp.stop()
