"""``rgw`` against one ``rgw sim`` (a subprocess for the module): truthful action
outcomes, progress on one scale, pipes, coerced input, doctor and top."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator

import pytest

from cli import exitcodes

from .conftest import ROOT, GatewayProcess, free_port
from .test_cli import rgw


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, ...]]:
    gp = GatewayProcess(free_port(), tmp_path_factory.mktemp("sim"), "--speed", "2", command="sim")
    try:
        gp.wait_ready(timeout=60)
        yield ("--connect", gp.locator)
    finally:
        gp.stop()


def test_a_failed_motion_is_not_reported_as_succeeded(sim: tuple[str, ...]) -> None:
    # MoveLine beyond the arm's reach: the controller refuses it (success: false)
    out = rgw(
        "action",
        "/control/move_robot",
        "{type: MoveLine, motion_group: Primary, target: [2, 0, 0, 1, 0, 0, 0]}",
        *sim,
    )
    assert out.returncode == exitcodes.FAILED, out.stdout + out.stderr
    status = next(line for line in out.stdout.splitlines() if line.startswith("status: "))
    assert "SUCCEEDED" not in status and ("FAILED" in status or "ABORTED" in status)
    assert "out of reach" in status  # the reason, on the line a person reads


def test_progress_is_percent_and_success_exits_zero(sim: tuple[str, ...]) -> None:
    out = rgw(
        "action",
        "/control/move_robot",
        "{type: MoveJoint, motion_group: Torso, target: [0, 0.2, -0.2]}",
        "--jsonl",
        *sim,
    )
    assert out.returncode == exitcodes.OK, out.stderr
    events = [json.loads(line) for line in out.stdout.splitlines()]
    assert events[0]["event"] == "accepted" and events[-1]["event"] == "result"
    assert events[-1]["outcome"] == "SUCCEEDED" and events[-1]["result"]["success"] is True
    progress = [e["progress"] for e in events if e["event"] == "feedback"]
    assert progress and all(0.0 <= p <= 100.0 for p in progress)
    assert progress[-1] == pytest.approx(100.0)  # MoveRobot's 0-1 shown as percent


def test_timeout_cancels_the_goal_and_says_so(sim: tuple[str, ...]) -> None:
    out = rgw(
        "action",
        "/control/move_robot",
        # 2.8 rad of LEFT_J1 at 2.5 rad/s: over a second of sim time, half at --speed 2
        "{type: MoveJoint, motion_group: Primary, target: [2.5, 0.2, 0, -1.3, 0, -0.6, 0]}",
        "--timeout",
        "0.2",
        *sim,
    )
    assert out.returncode == exitcodes.TIMEOUT, out.stdout + out.stderr
    assert "status: CANCELED" in out.stdout
    feedback = [line for line in out.stdout.splitlines() if line.startswith("feedback:")]
    assert feedback and "failed" not in feedback[-1]
    back = rgw(
        "action",
        "/control/move_robot",
        "{type: MoveJoint, motion_group: Primary, target: [-0.3, 0.2, 0, -1.3, 0, -0.6, 0]}",
        *sim,
    )
    assert back.returncode == exitcodes.OK, back.stdout + back.stderr


def test_echo_in_a_pipe(sim: tuple[str, ...]) -> None:
    three = rgw("echo", "/feedback/joint", "--count", "3", *sim)
    assert three.returncode == 0, three.stderr
    lines = three.stdout.splitlines()
    assert len(lines) == 3 and all(len(json.loads(x)["position"]) == 20 for x in lines)
    one = rgw("echo", "/feedback/joint", "--once", "--field", "position", *sim)
    assert one.returncode == 0 and len(json.loads(one.stdout)) == 20
    # `rgw echo ... | head -1`: the reader leaves; rgw ends quietly
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli.main", "echo", "/feedback/joint", *sim],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    assert json.loads(proc.stdout.readline())["name"][0] == "ANKLE"
    proc.stdout.close()
    try:
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.returncode == 0 and "Traceback" not in err and "BrokenPipe" not in err, err


def test_yaml_scalars_are_coerced_for_set_property(sim: tuple[str, ...]) -> None:
    out = rgw("call", "/control/set_property", "{property_type: SpeedRatio, value: 0.5}", *sim)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["success"] is True
    back = rgw("call", "/control/set_property", "{property_type: SpeedRatio, value: 1}", *sim)
    assert back.returncode == 0 and json.loads(back.stdout)["success"] is True


def test_doctor_and_top_against_the_sim(sim: tuple[str, ...]) -> None:
    doc = rgw("doctor", "--json", "--duration", "1", *sim)
    assert doc.returncode == exitcodes.OK, doc.stdout + doc.stderr
    checks = {c["name"]: c for c in json.loads(doc.stdout)["checks"]}
    assert checks["gateway"]["level"] == "ok" and "backend mujoco" in checks["gateway"]["detail"]
    assert checks["versions"]["level"] == "ok"
    assert checks["rate /feedback/joint"]["detail"].endswith("Hz")
    assert "sim clock" in checks["clock"]["detail"]
    table = rgw("doctor", "--duration", "0.5", *sim)
    assert table.returncode == 0 and "rate /feedback/joint" in table.stdout
    top = rgw("top", "--once", *sim)
    assert top.returncode == 0, top.stderr
    for text in (
        "mode AUTONOMOUS",
        "status ",
        "LEFT_J1",
        "RIGHT_J7",
        "base",
        "hand left",
        "events",
    ):
        assert text in top.stdout, text


def test_teleop_drives_the_base(sim: tuple[str, ...]) -> None:
    def x() -> float:
        out = rgw("echo", "/feedback/odom", "--once", "--field", "pose.pose.position.x", *sim)
        assert out.returncode == 0, out.stderr
        return float(out.stdout)

    x0 = x()
    # up to 0.5 m/s and held, at 20 Hz so that a starved process still beats the watchdog
    out = rgw("teleop", "--keys", "w" * 5 + "." * 35 + " ", "--rate", "20", *sim)
    assert out.returncode == exitcodes.OK, out.stderr
    assert x() - x0 > 0.005  # forward, in the odometry (it stays put to 1e-6 otherwise)
    no_tty = subprocess.run(  # stdin is not a terminal: it says so instead of waiting
        [sys.executable, "-m", "cli.main", "teleop", *sim],
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert no_tty.returncode == exitcodes.USAGE and "--keys" in no_tty.stderr


def test_a_progress_bar_on_a_terminal(sim: tuple[str, ...]) -> None:
    import os
    import pty

    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cli.main",
            "action",
            "/control/move_robot",
            "{type: MoveJoint, motion_group: Torso, target: [0, 0.1, -0.1]}",
            *sim,
        ],
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        stdout=slave,
        stderr=subprocess.PIPE,
        env={**os.environ, "COLUMNS": "100", "TERM": "xterm"},
    )
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the other end closed
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    assert proc.wait(timeout=60) == exitcodes.OK
    assert proc.stderr is not None
    proc.stderr.close()
    screen = b"".join(chunks).decode(errors="replace")
    assert "━" in screen and "100.0 %" in screen  # rich's bar, in percent
    assert "status: SUCCEEDED" in screen


def test_sim_keys_are_listed_and_callable(sim: tuple[str, ...]) -> None:
    """`rgw list --sim` names the simulator's _sim/ keys; `rgw call _sim/...` calls its
    services, checking the request first as for any service (issue 22.7)."""
    listed = rgw("list", "--sim")
    assert listed.returncode == exitcodes.OK, listed.stderr
    for key in ("_sim/motor_dropout", "_sim/place_obstacle", "_sim/ground_truth", "_sim/charging"):
        assert key in listed.stdout
    assert "_sim/motor_dropout" not in rgw("list").stdout  # the robot's interface alone
    out = rgw("call", "_sim/motor_dropout", "{joint: LEFT_J4, seconds: 0.5}", *sim)
    assert out.returncode == exitcodes.OK, out.stdout + out.stderr
    assert "LEFT_J4 drops out of EtherCAT OP" in out.stdout
    bad = rgw("call", "_sim/motor_dropout", "{joint: ELBOW, seconds: 0.5}", *sim)
    assert bad.returncode == exitcodes.USAGE and "ELBOW" in bad.stderr, bad.stderr
    assert "nothing was sent" in bad.stderr  # checked as any service request is
    none = rgw("call", "_sim/teleport", "{}", *sim)
    assert none.returncode == exitcodes.USAGE and "rgw list --sim" in none.stderr


def test_info_says_which_topics_are_best_effort_in_ros(sim: tuple[str, ...]) -> None:
    """A ROS subscriber with the default reliable QoS gets nothing from the IMU and the
    lidars: `rgw info` says so (issue 22.6)."""
    one = rgw("info", "/laser_scan/front", "--json", *sim)
    assert one.returncode == exitcodes.OK, one.stderr
    assert json.loads(one.stdout)["ros_qos"].startswith("best effort")
    state = json.loads(rgw("info", "/feedback/joint", "--json", *sim).stdout)
    assert state["ros_qos"].startswith("reliable")
    out = rgw("info", *sim)
    assert out.returncode == exitcodes.OK, out.stderr
    line = next(x for x in out.stdout.splitlines() if "best effort" in x)
    assert "/imu/chassis/refined" in line and "/laser_scan/rear" in line
    assert "/feedback/joint_sim" not in line
