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
from typing import Any

import pytest

from backends import NullBackend
from gateway.client import Robot, connect
from gateway.server import Gateway

ROOT = Path(__file__).resolve().parent.parent


def example(relative: str) -> Any:
    """The example script ``relative`` (to the repository) as a module of its own name:
    examples/secure/ and examples/fleet/ both have a make_config.py, and an import by
    the bare name got whichever the worker imported first (test_secure then ran the
    fleet's)."""
    import importlib.util

    path = ROOT / relative
    name = "example_" + "_".join(path.with_suffix("").relative_to(ROOT / "examples").parts)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None, path
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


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


#: Seconds for the first test of a process that needs the ROS 2 interface packages: it
#: builds them, or waits for the other worker's build (one to three minutes on two cores,
#: longer on a loaded machine); the rest keep the suite's per-test limit.
ROS2_BUILD_TIMEOUT = 1200
_ros2_built = False


#: Fixtures that start a process or a simulator: a test using one is ``slow`` (so is one
#: using a module-scoped fixture, and one marked so by hand), outside the fast tier.
SLOW_FIXTURES = frozenset({"gateway_process", "ros2_interfaces"})


def _module_scoped(item: pytest.Item) -> bool:
    """Whether the test uses a fixture that lives for its module (a simulator, a bridge):
    such a module runs in one xdist worker, so that the fixture is made once."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(
        fd.scope in ("module", "package", "class")
        for defs in info.name2fixturedefs.values()
        for fd in defs
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Group each module with a module-scoped fixture for ``--dist loadgroup``, and run
    those groups first (the longest pieces of work first, so that neither worker is left
    with one at the end); the rest follow, spread test by test."""
    grouped: dict[str, list[pytest.Item]] = {}
    loose: list[pytest.Item] = []
    modules: dict[str, list[pytest.Item]] = {}
    for item in items:
        mod = item.nodeid.split("::", 1)[0]
        modules.setdefault(mod, []).append(item)
        if _module_scoped(item) or SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
    for mod, its in modules.items():
        if any(_module_scoped(i) for i in its):
            for i in its:
                i.add_marker(pytest.mark.xdist_group(mod))
            grouped[mod] = its
        else:
            loose.extend(its)
    items[:] = [i for its in grouped.values() for i in its] + loose


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_protocol(item: pytest.Item) -> Iterator[None]:
    # outermost, so that pytest-timeout (a wrapper too) reads the mark added here
    global _ros2_built
    if not _ros2_built and "ros2_interfaces" in getattr(item, "fixturenames", ()):
        item.add_marker(pytest.mark.timeout(ROS2_BUILD_TIMEOUT))
        _ros2_built = True
    yield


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


#: A test outside the slow tier that takes longer than this (call and set-up, seconds)
#: is named at the end of the run, so the fast tier stays fast as tests are added.
FAST_TIER_BUDGET = 2.0
_over_budget: list[tuple[str, float]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    # (in the xdist controller too: the workers' reports come here, with their keywords)
    fast = report.when in ("setup", "call") and "slow" not in report.keywords
    if fast and report.duration > FAST_TIER_BUDGET:
        _over_budget.append((report.nodeid, report.duration))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if _over_budget:
        terminalreporter.section("fast tier over budget: mark these @pytest.mark.slow")
        for nodeid, seconds in sorted(_over_budget, key=lambda x: -x[1]):
            terminalreporter.write_line(f"{seconds:6.2f}s {nodeid}")


def pytest_configure(config: pytest.Config) -> None:
    # A run started in the background of a non-interactive shell (`cmd &`) inherits
    # SIGINT ignored, and so would every process the tests start: the tests that Ctrl-C
    # a client or a gateway then wait for an exit that never comes
    import signal

    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
