"""``rgw`` as a new user meets it (issue 26): every outcome told, nothing that hangs,
against one ``rgw sim`` for the module (hands fitted, no cameras)."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import re
import struct
import subprocess
import sys
import termios
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from cli import exitcodes
from gateway.client import connect

from .conftest import ROOT, GatewayProcess, free_port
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
    # hands fitted: the grippers' commands are listed unavailable (they said available);
    # their feedback is published (state UNKNOWN), so it stays available
    assert eps["/control/gripper/left"] is False and eps["/control/gripper/right"] is False
    assert eps["/control/hand/left"] is True and eps["/feedback/gripper/right"] is True
    out = rgw("pub", "/control/gripper/left", "{position: [50]}", *sim)
    assert out.returncode == exitcodes.UNAVAILABLE, out.stdout + out.stderr
    assert "/control/gripper/left" in out.stderr and "not available" in out.stderr


def test_pub_that_the_gateway_accepts_exits_zero(sim: tuple[str, ...]) -> None:
    out = rgw("pub", "/control/joint_position", "{name: [NECK1], position: [0.0]}", *sim)
    assert out.returncode == exitcodes.OK, out.stderr
    assert out.stderr == ""


@pytest.mark.slow  # starts processes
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
            "--timeout",
            "60",
        )
        assert out.returncode == exitcodes.REJECTED, out.stdout + out.stderr
        assert "the gateway refused the message" in out.stderr and "[read_only]" in out.stderr
        assert out.stderr.count("refused") == 1
    finally:
        gp.stop()


# --- each outcome said once, in plain words ------------------------------------------------


@pytest.mark.slow  # starts processes
def test_a_refusal_has_one_prefix() -> None:
    out = rgw("schema")
    assert out.returncode == exitcodes.USAGE
    assert out.stderr.startswith("rgw schema: give") and out.stderr.count("rgw schema:") == 1


@pytest.mark.slow  # starts processes
def test_a_bad_message_is_refused_in_plain_words() -> None:
    out = rgw("pub", "/control/cmd_vel", '{linear: {x: "fast"}}')
    assert out.returncode == exitcodes.USAGE
    assert "linear.x: expected a number, got a string; nothing was sent" in out.stderr
    assert "`" not in out.stderr, out.stderr  # msgspec's "Expected `float`, got `str`"
    out = rgw("action", "/supervisor/change_system_mode", "{target_mode: [1]}")
    assert "target_mode: expected a mapping {...}, got a list [...]" in out.stderr, out.stderr


def _on_a_terminal(*args: str, size: tuple[int, int] = (80, 24)) -> tuple[int, str]:
    """``rgw ARGS`` with stdout and stderr on one pseudo-terminal of ``size`` (columns,
    lines), as a person runs it."""
    main, sub = pty.openpty()
    fcntl.ioctl(sub, termios.TIOCSWINSZ, struct.pack("HHHH", size[1], size[0], 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli.main", *args], cwd=ROOT, stdout=sub, stderr=sub, env=env
    )
    os.close(sub)
    chunks = []
    while True:
        try:
            data = os.read(main, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(main)
    return proc.wait(timeout=60), b"".join(chunks).decode(errors="replace")


def test_a_call_that_fails_is_said_once_on_a_terminal(sim: tuple[str, ...]) -> None:
    rc, text = _on_a_terminal("call", "/map_manager/load_map", "{map_name: nosuchmap}", *sim)
    assert rc == exitcodes.FAILED, text
    assert text.count("no map named 'nosuchmap'") == 1, text


@pytest.mark.slow  # starts processes
def test_viewer_without_a_display_is_cannot_serve() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess_rgw(
        env, "sim", "--viewer", "--no-cameras", "--listen", f"127.0.0.1:{free_port()}"
    )
    assert out.returncode == exitcodes.CANNOT_SERVE, out.stderr
    assert "--viewer needs a display" in out.stderr


def subprocess_rgw(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


def _empty_recording(path: Path) -> Path:
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    return path


@pytest.mark.slow  # starts processes
@pytest.mark.parametrize(
    "before",
    [["--step"], ["--topics", "/feedback/joint", "/feedback/odom"]],
    ids=["step", "topics"],
)
def test_play_keeps_the_file_after_an_open_option(tmp_path: Path, before: list[str]) -> None:
    # argparse gave FILE to --step (not a number: an error) or to --topics (then "FILE is
    # required"); the recording is what the user named
    path = _empty_recording(tmp_path / "run.mcap")
    out = rgw("play", *before, str(path), "--info")
    assert "required" not in out.stderr and "invalid" not in out.stderr, out.stderr
    assert out.returncode == exitcodes.OK, out.stderr
    assert out.stdout.strip(), "nothing printed for --info"


# --- doctor and top ---------------------------------------------------------------------


def test_doctor_counts_as_info_does_and_a_healthy_sim_is_ok(sim: tuple[str, ...]) -> None:
    info = json.loads(rgw("info", "--json", *sim).stdout)
    served = len(info["endpoints"])
    up = sum(1 for e in info["endpoints"] if e["available"])
    doc = rgw("doctor", "--json", "--duration", "1", *sim)
    checks = {c["name"]: c for c in json.loads(doc.stdout)["checks"]}
    detail = checks["endpoints"]["detail"]
    m = re.match(r"(\d+) served, (\d+) available .*?(?:, (\d+) unavailable: (.*))?$", detail)
    assert m is not None, detail
    assert (int(m.group(1)), int(m.group(2))) == (served, up), detail  # "60 served, 56"
    named = m.group(4) or ""
    more = re.search(r" and (\d+) more$", named)
    listed = len(named.split(", ")) + (int(more.group(1)) if more else 0) if named else 0
    assert listed == served - up, detail
    # unavailable by design here (no cameras, mapping outside MAPPING, the grippers)
    assert checks["endpoints"]["level"] == "ok", detail


def test_top_fits_a_terminal_of_80_by_24(sim: tuple[str, ...]) -> None:
    rc, text = _on_a_terminal("top", "--once", *sim, size=(80, 24))
    assert rc == exitcodes.OK, text
    plain = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", text).replace("\r", "")
    lines = plain.rstrip("\n").split("\n")
    assert len(lines) <= 24 and max(len(line) for line in lines) <= 80, plain
    for word in ("LEFT_J1", "RIGHT_J7", "ANKLE", "hand left", "hand right", "base", "events"):
        assert word in plain, word


# --- record: robot time, progress in a pipe, what was lost -------------------------------


def test_record_in_a_pipe_says_robot_time_and_progress(
    sim: tuple[str, ...], tmp_path: Path
) -> None:
    out = rgw("record", "/feedback/joint", "-o", str(tmp_path / "r.mcap"), "--duration", "2", *sim)
    assert out.returncode == exitcodes.OK, out.stderr
    lines = out.stderr.splitlines()
    # 2 s of the robot's clock take at least 2 s of wall time: one progress line or more
    assert any(ln.startswith("recording: ") and "of 2 s of robot time" in ln for ln in lines)
    last = next(ln for ln in lines if ln.startswith("recorded "))
    assert re.search(r"[\d.]+ of 2 s of robot time in \d+ s", last), last
    # played back in a pipe: progress lines too (into the namespace 'replay')
    out = rgw("play", str(tmp_path / "r.mcap"), *sim)
    assert out.returncode == exitcodes.OK, out.stderr
    assert re.search(r"^playing: [\d.]+ of [\d.]+ s of the recording", out.stderr, re.M), out.stderr


def test_what_was_lost_is_counted_per_topic() -> None:
    from gateway.record.recorder import Stats

    s = Stats()
    s.per_topic = {"/feedback/joint_sim": 376, "/feedback/odom": 100, "/events": 3}
    s.span_ns = {
        "/feedback/joint_sim": (0, 2_000_000_000),  # 2 s at 200 Hz: 401 expected
        "/feedback/odom": (0, 1_980_000_000),  # 50 Hz: 100 expected, all there
        "/events": (0, 2_000_000_000),  # no nominal rate: not judged
    }
    rates = {"/feedback/joint_sim": 200.0, "/feedback/odom": 50.0}
    assert s.missing(rates) == {"/feedback/joint_sim": (376, 401)}


# --- camera images to files, bandwidth ---------------------------------------------------


@pytest.fixture(scope="module")
def camsim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, ...]]:
    """A sim with its cameras, small and slow (the renderer is real: MuJoCo through EGL)."""
    gp = GatewayProcess(
        free_port(), tmp_path_factory.mktemp("cams"), "--camera", "all=64x48@5", command="sim"
    )
    try:
        gp.wait_ready(timeout=120)
        # the gateway answers before its renderer does: the cameras come up after
        deadline = time.monotonic() + 120
        while not _camera_up(gp.locator):
            assert time.monotonic() < deadline, "the cameras did not come up"
            time.sleep(0.5)
        yield ("--connect", gp.locator)
    finally:
        gp.stop()


def _camera_up(locator: str) -> bool:
    with connect(locator, timeout=30) as robot:
        return robot.available("/camera/left_eye")


def test_echo_saves_camera_images(camsim: tuple[str, ...], tmp_path: Path) -> None:
    pil = pytest.importorskip("PIL.Image")
    for topic, folder, mode in (
        ("/camera/left_eye", "eye", "RGB"),
        ("/camera_l/depth/image_rect_raw", "depth", "I;16"),
    ):
        out = rgw("echo", topic, "--save", str(tmp_path / folder), "--count", "2", *camsim)
        assert out.returncode == exitcodes.OK, out.stderr
        files = sorted((tmp_path / folder).iterdir())
        assert [f.name for f in files] == ["000001.png", "000002.png"], out.stdout
        assert "wrote " in out.stdout and "64x48" in out.stdout
        with pil.open(files[0]) as im:
            assert im.size == (64, 48) and im.mode.startswith(mode[:3]), im.mode
    out = rgw("echo", "/camera/kfc_compressed", "--save", str(tmp_path / "kfc"), "--once", *camsim)
    assert out.returncode == exitcodes.OK, out.stderr
    (jpeg,) = (tmp_path / "kfc").iterdir()
    assert jpeg.suffix == ".jpg" and jpeg.read_bytes()[:2] == b"\xff\xd8"
    # not a camera: refused by name before anything is written
    out = rgw("echo", "/feedback/joint", "--save", str(tmp_path / "no"), *camsim)
    assert out.returncode == exitcodes.USAGE and "camera images" in out.stderr
    assert not (tmp_path / "no").exists()


def test_echo_bw(camsim: tuple[str, ...]) -> None:
    out = rgw("echo", "/camera/left_eye", "--bw", "--count", "10", *camsim)
    assert out.returncode == exitcodes.OK, out.stderr
    m = re.search(r"mean: ([\d.]+) KB", out.stdout)
    assert m is not None, out.stdout
    assert float(m.group(1)) > 64 * 48 * 3 / 1000  # an rgb8 frame of 64x48, and a header
