"""``rgw`` fails fast and plainly: no gateway, bad locators, typos, bad input, timeouts,
a port in use. Each outcome has its own exit status (cli/exitcodes.py)."""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from backends import NullBackend
from cli import exitcodes
from cli.inputs import message
from cli.main import main
from gateway.server import Gateway
from schemas import ChangeSystemMode_Goal, SetProperty_Request

from .conftest import free_port, locator
from .test_cli import rgw


@pytest.fixture(scope="module")
def null_port(tmp_path_factory: pytest.TempPathFactory) -> Iterator[int]:
    port = free_port()
    gw = Gateway(NullBackend(), listen=[locator(port)], state_dir=tmp_path_factory.mktemp("gw"))
    try:
        yield port
    finally:
        gw.close()


class Run:
    """``rgw ARGS`` in this process (same code path as the subprocess, less start-up)."""

    def __init__(self, capsys: pytest.CaptureFixture[str]) -> None:
        self.capsys = capsys

    def __call__(self, *argv: str) -> tuple[int, str, str]:
        self.capsys.readouterr()
        code = main(list(argv))
        out = self.capsys.readouterr()
        return code, out.out, out.err


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str]) -> Run:
    return Run(capsys)


def one_plain_line(err: str) -> None:
    assert err.count("\n") == 1, err
    assert "Traceback" not in err and ".rs:" not in err, err


@pytest.mark.slow
def test_no_gateway_fails_at_once_with_a_hint(run: Run) -> None:
    dead = locator(free_port())  # nothing listens there
    t0 = time.monotonic()
    out = rgw("echo", "/feedback/joint", "--connect", dead, "--timeout", "30")
    assert time.monotonic() - t0 < 20, "waited instead of failing at once"
    assert out.returncode == exitcodes.NO_GATEWAY, out.stderr
    one_plain_line(out.stderr)
    assert "connection refused" in out.stderr and "`rgw sim`" in out.stderr
    for argv in (
        ("info",),
        ("call", "/map_manager/get_map_list"),
        ("action", "/supervisor/change_system_mode", "{target_mode: 1}"),
        ("pub", "/control/cmd_vel", "{linear: {x: 0.1}}"),
        ("top", "--once"),
    ):
        t0 = time.monotonic()
        code, _, err = run(*argv, "--connect", dead, "--timeout", "30")
        assert time.monotonic() - t0 < 20, argv  # far below --timeout 30: it did not wait
        assert code == exitcodes.NO_GATEWAY, (argv, err)
        one_plain_line(err)


def test_locators_people_type(null_port: int, run: Run) -> None:
    code, out, err = run("info", "--json", "--connect", f"127.0.0.1:{null_port}")
    assert code == 0, err
    assert json.loads(out)["backend"] == "none"
    code, _, err = run("info", "--connect", "localhost")
    assert code == exitcodes.USAGE and "tcp/HOST:PORT" in err
    one_plain_line(err)


@pytest.mark.slow
def test_serve_refuses_a_port_in_use_and_a_bad_listen(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = rgw("serve", "--listen", locator(port), "--state-dir", str(tmp_path))
    assert out.returncode == exitcodes.CANNOT_SERVE
    one_plain_line(out.stderr)
    assert f"port {port} is already in use" in out.stderr
    bad = rgw("serve", "--listen", "nonsense/127.0.0.1:1", "--state-dir", str(tmp_path))
    assert bad.returncode == exitcodes.CANNOT_SERVE and "unknown protocol" in bad.stderr
    one_plain_line(bad.stderr)


def test_names_are_checked_with_suggestions(null_port: int, run: Run) -> None:
    ep = ("--connect", locator(null_port), "--timeout", "30")
    typo = rgw("echo", "/feedback/joit", *ep)
    assert typo.returncode == exitcodes.USAGE
    assert "did you mean /feedback/joint" in typo.stderr
    one_plain_line(typo.stderr)
    for argv, code, text in (
        (("echo", "/control/move_robot"), exitcodes.USAGE, "rgw action /control/move_robot"),
        (("echo", "/feedback/joint", "--field", "positon"), exitcodes.USAGE, "mean position"),
        # the null backend serves no joints: refused at once, not a silent wait
        (("echo", "/feedback/joint"), exitcodes.UNAVAILABLE, "not available"),
        (("pub", "/control/joint_position", "{name: [NECK1], position: [0]}"),
         exitcodes.UNAVAILABLE, "not available"),
        (("call", "/control/set_property", "{property_type: SpeedRatoi, value: 0.5}"),
         exitcodes.USAGE, "did you mean SpeedRatio"),
        (("call", "/control/set_property", "{property_type: Speed, value: 0.5}"),
         exitcodes.USAGE, "allowed: CartDampingRatio, CartStiffness, ClearError"),
        (("action", "/supervisor/change_system_mode", "{target_mode: MAPPIN}"),
         exitcodes.USAGE, "did you mean MAPPING"),
        (("action", "/control/move_robot", "{type: MoveJiont, motion_group: Torso}"),
         exitcodes.USAGE, "did you mean MoveJoint"),
        (("action", "/control/move_robot", "{type: MoveJoint, motion_group: Toso}"),
         exitcodes.USAGE, "did you mean Torso"),
        (("pub", "/control/cmd_vel", "{linear: {x: 0.2}, angluar: {z: 0}}"),
         exitcodes.USAGE, "did you mean angular?); fields: linear, angular"),
        (("call", "/control/set_property", "{property_type: SwitchRunMode, value: 7}"),
         exitcodes.USAGE, "0 (position), 1 (joint impedance), 2 (drag)"),
    ):  # fmt: skip
        t0 = time.monotonic()
        got, _, err = run(*argv, *ep)
        assert got == code and text in err, (argv, err)
        assert time.monotonic() - t0 < 20, argv  # --timeout 30: no silent wait
        one_plain_line(err)


def test_yaml_input_is_coerced_to_the_schema() -> None:
    assert message("{property_type: SpeedRatio, value: 0.5}", SetProperty_Request) == {
        "property_type": "SpeedRatio",
        "value": "0.5",
    }
    tcp = message(
        "{property_type: TcpPrimary, value: [0, 0, 0.1, 1, 0, 0, 0]}", SetProperty_Request
    )
    assert tcp["value"] == "0, 0, 0.1, 1, 0, 0, 0"
    assert message('{"target_mode": {"mode": 3}}', ChangeSystemMode_Goal) == {
        "target_mode": {"mode": 3}
    }
    assert message("{target_mode: mapping, startup: 'yes'}", ChangeSystemMode_Goal) == {
        "target_mode": {"mode": 3},
        "startup": True,
    }


def test_bad_input_is_refused_before_sending(null_port: int, run: Run) -> None:
    ep = ("--connect", locator(null_port))
    code, _, err = run("pub", "/control/cmd_vel", "{linear: {x: 0.2}", *ep)
    assert code == exitcodes.USAGE and "not valid YAML or JSON" in err
    one_plain_line(err)
    code, _, err = run("pub", "/control/cmd_vel", "{linear: {x: 4}}", *ep)
    assert code == exitcodes.USAGE and "linear.x" in err and "nothing was sent" in err
    one_plain_line(err)


def test_waiting_commands_honour_timeout(null_port: int) -> None:
    ep = ("--connect", locator(null_port))
    t0 = time.monotonic()
    out = rgw("echo", "_gateway/events", "--timeout", "1", *ep)  # nothing refused: silent
    assert out.returncode == exitcodes.TIMEOUT, out.stderr
    assert "no a message" not in out.stderr and "within 1 s" in out.stderr
    assert time.monotonic() - t0 < 20
    hz = rgw("echo", "_gateway/events", "--hz", "--timeout", "1.5", *ep)
    assert hz.returncode == exitcodes.TIMEOUT and "no new messages" in hz.stdout
    one_plain_line(out.stderr)


def test_unavailable_service_and_a_mode_switch(null_port: int, run: Run) -> None:
    ep = ("--connect", locator(null_port))
    code, out, _ = run("call", "/map_manager/get_map_list", "--jsonl", *ep)
    assert code == exitcodes.UNAVAILABLE
    assert json.loads(out)["error"]["code"] == "unavailable"
    code, out, err = run(
        "action", "/supervisor/change_system_mode", "{target_mode: AUTONOMOUS}", *ep
    )
    assert code == exitcodes.OK, err
    assert "status: SUCCEEDED" in out and "100.0 %" in out


def test_info_of_one_endpoint(null_port: int, run: Run) -> None:
    ep = ("--connect", locator(null_port))
    code, out, _ = run("info", "/supervisor/system_status", *ep)
    assert code == exitcodes.OK and "available:  True" in out and "kind:       pub" in out
    code, out, _ = run("info", "/feedback/joint", "--json", *ep)  # the null backend: none
    assert code == exitcodes.UNAVAILABLE and json.loads(out)["available"] is False
    code, _, err = run("info", "/feedback/joit", *ep)
    assert code == exitcodes.USAGE and "did you mean /feedback/joint" in err


def test_a_bad_zenoh_config_is_one_line(null_port: int, run: Run, tmp_path: Path) -> None:
    bad = tmp_path / "bad.json5"
    bad.write_text("{mode: ")
    code, _, err = run("info", "--connect", locator(null_port), "--zenoh-config", str(bad))
    assert code == exitcodes.USAGE and "bad.json5" in err
    one_plain_line(err)
    code, _, err = run(
        "serve", "--listen", locator(free_port()), "--zenoh-config", str(tmp_path / "none"),
        "--state-dir", str(tmp_path),
    )  # fmt: skip
    assert code == exitcodes.CANNOT_SERVE and "No such file" in err
    one_plain_line(err)
