"""Shared fixtures: free loopback ports, gateways in-process and as subprocesses.

Everything stays on 127.0.0.1 with multicast scouting off (the project's defaults).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from backends import NullBackend
from gateway.client import Robot, connect
from gateway.server import Gateway

ROOT = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def locator(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


@pytest.fixture
def port() -> int:
    return free_port()


@pytest.fixture
def gateway(port: int, tmp_path: Path) -> Iterator[Gateway]:
    gw = Gateway(NullBackend(), listen=[locator(port)], state_dir=tmp_path)
    try:
        yield gw
    finally:
        gw.close()


@pytest.fixture
def robot(gateway: Gateway, port: int) -> Iterator[Robot]:
    with connect(locator(port), timeout=10) as r:
        yield r


class GatewayProcess:
    """``rgw serve`` in a subprocess, ended by its pid."""

    def __init__(self, port: int, state_dir: Path, *extra: str, command: str = "serve") -> None:
        self.port = port
        self.locator = locator(port)
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.log_path = state_dir / f"gateway-{port}.log"
        self._log = self.log_path.open("w")
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "cli.main",
                command,
                "--listen",
                self.locator,
                "--state-dir",
                str(state_dir),
                *extra,
            ],
            cwd=ROOT,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    # a cold start (imports, the model) takes ~5 s alone and 30 s or more on a loaded
    # 2-core machine: the bound is for a gateway that never comes, not for a slow one
    def wait_ready(self, namespace: str = "", timeout: float = 60.0) -> None:
        with connect(self.locator, namespace=namespace, timeout=timeout, wait=timeout):
            pass

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=30)  # a loaded machine slows the renderer's exit
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.log_path.read_text()


@pytest.fixture
def gateway_process(tmp_path: Path) -> Iterator[GatewayProcess]:
    gp = GatewayProcess(free_port(), tmp_path)
    try:
        gp.wait_ready()
        yield gp
    finally:
        gp.stop()


def wait_until(pred, timeout: float = 5.0, interval: float = 0.01) -> bool:  # type: ignore[no-untyped-def]
    """Poll ``pred`` until true or ``timeout``; returns the last value."""
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v or time.monotonic() > deadline:
            return bool(v)
        time.sleep(interval)


#: Seconds for the first test that needs the ROS 2 interface packages: it builds them
#: (one to three minutes on two cores, longer on a loaded machine); the rest keep the
#: suite's per-test limit.
ROS2_BUILD_TIMEOUT = 1200


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    first = next((i for i in items if "ros2_interfaces" in getattr(i, "fixturenames", ())), None)
    if first is not None:
        first.add_marker(pytest.mark.timeout(ROS2_BUILD_TIMEOUT))


@pytest.fixture(scope="session")
def ros2_interfaces() -> Path:
    """The robot's ROS 2 interface packages, built into this environment once per run
    (``rgw ros2-interfaces install``; a no-op when the installed ones are current)."""
    pytest.importorskip("rclpy")
    from gateway.ros2 import build

    prefix = Path(sys.prefix).resolve()
    try:
        build.check_toolchain(prefix)
    except build.BuildError as e:
        pytest.skip(str(e))
    build.install(prefix, say=lambda _: None)
    return prefix
