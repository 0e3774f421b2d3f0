"""``rgw`` as a user runs it, against a gateway."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from backends import NullBackend
from cli import exitcodes
from cli.main import build_parser, main
from gateway.client import Robot
from gateway.server import Gateway
from gateway.supervisor import Supervisor

from .conftest import ROOT, free_port, locator

#: Every command of the parser, those other modules register included.
COMMANDS = sorted(build_parser()._subparsers._group_actions[0].choices)  # type: ignore[union-attr]


def rgw(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize("command", COMMANDS)
def test_every_help_has_an_example(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:  # in this process: no start-up to pay
        main([command, "--help"])
    assert done.value.code == 0
    assert "examples:\n  rgw " + command in capsys.readouterr().out


@pytest.mark.slow
def test_list_table() -> None:
    out = rgw("list").stdout
    assert "/control/move_robot_sim" in out and "71 names" in out


@pytest.mark.slow
def test_info_call_and_errors(gateway: Gateway, port: int) -> None:
    ep = ["--connect", locator(port)]
    info = json.loads(rgw("info", "--json", *ep).stdout)
    assert info["backend"] == "none" and len(info["endpoints"]) == 60  # 58 and 2 sim extras
    table = rgw("info", *ep).stdout
    assert "/control/move_robot" in table and "60 endpoints" in table
    bad = rgw("call", "/mapping_node/set_map_name", '{"map_name": "no/slash"}', *ep)
    assert bad.returncode == exitcodes.USAGE and "map_name" in bad.stderr
    err = rgw("call", "/map_manager/get_map_list", *ep)
    assert err.returncode == exitcodes.UNAVAILABLE
    assert json.loads(err.stdout.strip().splitlines()[-1])["error"]["code"] == "unavailable"


@pytest.mark.slow
def test_action_prints_feedback_and_result(gateway: Gateway, port: int) -> None:
    out = rgw(
        "action",
        "/supervisor/change_system_mode",
        '{"target_mode": {"mode": 1}}',
        "--connect",
        locator(port),
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("goal accepted: ")
    assert any(
        line.startswith("feedback: ") and "switching to AUTONOMOUS" in line for line in lines
    )
    assert any(line.startswith("status: SUCCEEDED") for line in lines)
    assert '"success": true' in out.stdout
    rej = rgw(
        "action",
        "/supervisor/change_system_mode",
        '{"target_mode": {"mode": 7}}',
        "--connect",
        locator(port),
    )
    assert rej.returncode == exitcodes.USAGE and "target_mode.mode: 7 is not one of" in rej.stderr


@pytest.mark.slow
def test_action_ctrl_c_cancels(tmp_path: Path) -> None:
    port = free_port()
    # Slow services (2 s a step), so the switch is surely still running at Ctrl-C.
    gw = Gateway(NullBackend(), listen=[locator(port)], providers=[Supervisor(step_s=2.0)])
    try:
        _ctrl_c(port)
    finally:
        gw.close()


def _ctrl_c(port: int) -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cli.main",
            "action",
            "/supervisor/change_system_mode",
            '{"target_mode": {"mode": 4}}',
            "--connect",
            locator(port),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()  # blocks until the goal is accepted
    assert line.startswith("goal accepted")
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert "canceling" in err and "status: CANCELED" in out
    assert proc.returncode == exitcodes.CANCELED


@pytest.mark.slow
def test_pub_checks_and_echo(gateway: Gateway, port: int, robot: Robot) -> None:
    ep = ["--connect", locator(port)]
    bad = rgw("pub", "/control/cmd_vel", '{"linear": {"x": 4}}', *ep)
    assert bad.returncode != 0 and "linear.x" in bad.stderr
    echo = subprocess.Popen(
        [sys.executable, "-m", "cli.main", "echo", "_gateway/events", "--count", "1", *ep],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 30
        while echo.poll() is None and time.monotonic() < deadline:
            # a valid command the null backend cannot serve: an event each time
            robot.publish("/control/omni_chassis", {"position": [0] * 4, "speed": [0] * 4})
            time.sleep(0.2)
        out, _ = echo.communicate(timeout=10)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    ev = json.loads(out.splitlines()[0])  # piped: one JSON object a line
    assert ev["source"] == "/control/omni_chassis" and ev["code"] == "unavailable"


@pytest.mark.slow
def test_echo_hz(gateway: Gateway, port: int) -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cli.main",
            "echo",
            "/supervisor/system_status",
            "--hz",
            "--connect",
            locator(port),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    try:
        deadline = time.monotonic() + 30
        rate_line = ""
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if line.startswith("average rate"):
                rate_line = line
                break
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    rate = float(rate_line.split(":")[1])
    assert 0.5 < rate < 2.0  # the supervisor publishes at 1 Hz


@pytest.mark.slow
def test_schema() -> None:
    out = json.loads(rgw("schema", "sensor_msgs/msg/JointState").stdout)
    assert set(out["$defs"]["JointState"]["properties"]) == {
        "header",
        "name",
        "position",
        "velocity",
        "effort",
    }
    assert rgw("schema", "nope/msg/Nothing").returncode != 0


@pytest.mark.slow
def test_help_lists_every_exit_status_and_version() -> None:
    out = rgw("--help").stdout
    for code, meaning in exitcodes.MEANINGS.items():
        assert f"  {code}  {meaning}" in out
    assert len(set(exitcodes.MEANINGS)) == len(exitcodes.MEANINGS) == 9
    v = rgw("--version")
    assert v.returncode == 0 and v.stdout.startswith("rgw ") and "wire contract" in v.stdout


@pytest.mark.slow
def test_echo_says_when_the_gateway_goes_and_comes_back(tmp_path: Path) -> None:
    import queue
    import threading

    port = free_port()
    gw = Gateway(NullBackend(), listen=[locator(port)], state_dir=tmp_path)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cli.main",
            "echo",
            "/supervisor/system_status",
            "-e",
            locator(port),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: queue.Queue[tuple[str, str]] = queue.Queue()
    readers = [
        threading.Thread(
            target=lambda s=stream, n=name: [lines.put((n, x)) for x in s], daemon=True
        )
        for name, stream in (("out", proc.stdout), ("err", proc.stderr))
    ]
    for r in readers:
        r.start()

    def until(pred: object, timeout: float = 30) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                name, line = lines.get(timeout=0.5)
            except queue.Empty:
                continue
            if pred(name, line):  # type: ignore[operator]
                return line
        raise AssertionError("not seen in time")

    try:
        until(lambda n, x: n == "out" and "current_mode" in x)  # echoing
        gw.close()
        assert until(lambda n, x: n == "err") == "rgw echo: the gateway went away\n"
        gw = Gateway(NullBackend(), listen=[locator(port)], state_dir=tmp_path)
        assert until(lambda n, x: n == "err") == "rgw echo: the gateway is back\n"
        until(lambda n, x: n == "out" and "current_mode" in x)  # and again
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
        gw.close()
        for r in readers:
            r.join(timeout=5)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
    assert proc.returncode == 0
