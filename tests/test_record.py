"""``rgw record`` and ``rgw play``: what is recorded is what was published, message for
message, read back with the ``mcap`` library; what is played is what was recorded; bad
files, names and full disks get a clear message and leave a readable file."""

from __future__ import annotations

import itertools
import os
import re
import resource
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh
from mcap.reader import NonSeekingReader, make_reader

from backends import NullBackend
from cli.main import main
from gateway.client import connect
from gateway.record import Recorder, RecordingFile, select
from gateway.record.channels import feedback_struct
from gateway.server import Gateway
from gateway.transport import CODEC, Node
from schemas import (
    Event,
    Header,
    JointState,
    MoveRobot_Feedback,
    Odometry,
    Time,
    Twist,
    Vector3,
)

from .conftest import ROOT, GatewayProcess, free_port, locator, wait_until

FB = feedback_struct("robot_interfaces/action/MoveRobot")


def rgw(*args: str, timeout: float = 60, **kw: Any) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        **kw,
    )


def messages(n: int) -> list[tuple[str, msgspec.Struct]]:
    """``n`` distinct messages on three kinds of channel: topics the robot publishes, a
    command and an action's feedback. (The gateway, with no robot, answers each command
    with an event: a fourth kind.)"""
    out: list[tuple[str, msgspec.Struct]] = []
    for i in range(n):
        st = Time(sec=100 + i // 1000, nanosec=(i % 1000) * 1_000_000)
        out.append(
            (
                "feedback/joint_sim",
                JointState(
                    header=Header(stamp=st),
                    name=["NECK1", "NECK2"],
                    position=[0.001 * i, -0.5 + i / 7],
                    velocity=[0.0, 1e-9 * i],
                    effort=[i * 0.25, 3.0],
                ),
            )
        )
        if i % 4 == 0:
            out.append(("feedback/odom", Odometry(header=Header(stamp=st, frame_id="odom"))))
        if i % 8 == 0:
            out.append(("control/cmd_vel", Twist(linear=Vector3(x=0.001 * i))))
        if i % 10 == 0:
            out.append(
                (
                    "control/move_robot_sim/_action/feedback",
                    FB(
                        goal_id="ab" * 16,
                        feedback=MoveRobot_Feedback(request_id=i, progress=i / n, state="Run"),
                    ),
                )
            )
    return out


TYPES: dict[str, type[msgspec.Struct]] = {
    "/feedback/joint_sim": JointState,
    "/feedback/odom": Odometry,
    "/control/cmd_vel": Twist,
    "/control/move_robot_sim/_action/feedback": FB,
    "/_gateway/events": Event,
}


def read_back(path: Path) -> dict[str, list[Any]]:
    """The file's messages per topic, decoded as their Structs, with the mcap library."""
    out: dict[str, list[Any]] = {}
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            assert schema is not None and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json"
            t = TYPES.get(channel.topic)
            if t is not None:
                out.setdefault(channel.topic, []).append(CODEC.decode(message.data, t, "json"))
    return out


@pytest.fixture
def gw(tmp_path: Path) -> Iterator[tuple[Gateway, int]]:
    port = free_port()
    g = Gateway(NullBackend(), listen=[locator(port)], state_dir=tmp_path)
    try:
        yield g, port
    finally:
        g.close()


def publish_all(port: int, msgs: list[tuple[str, msgspec.Struct]]) -> None:
    """Publish as a client of the gateway would, never dropping (congestion: block)."""
    with Node.open(mode="client", connect=[locator(port)]) as node:
        pubs = {
            k: node.session.declare_publisher(
                k,
                encoding=zenoh.Encoding("application/msgpack"),
                congestion_control=zenoh.CongestionControl.BLOCK,
                reliability=zenoh.Reliability.RELIABLE,
            )
            for k in {k for k, _ in msgs}
        }
        # the recorder's subscriptions reach this session
        assert wait_until(lambda: all(p.matching_status.matching for p in pubs.values()), 10)
        for k, m in msgs:
            pubs[k].put(CODEC.encode(m, "msgpack"))


def expected(msgs: list[tuple[str, msgspec.Struct]]) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {}
    for k, m in msgs:
        out.setdefault("/" + k, []).append(m)
    return out


def record_in_process(
    port: int, path: Path, msgs: list[tuple[str, msgspec.Struct]], chunk: int = 4 << 20
) -> None:
    with connect(locator(port), timeout=10) as robot:
        rec = Recorder(
            robot.node.session,
            robot.info,
            select(robot.info, []),
            RecordingFile(path),
            flush_bytes=chunk,
        )
        rec.start()
        publish_all(port, msgs)
        want = expected(msgs)
        want["/_gateway/events"] = want["/control/cmd_vel"]  # one refusal per command
        assert wait_until(
            lambda: all(rec.stats.per_topic.get(t, 0) >= len(v) for t, v in want.items()), 20
        ), rec.stats.per_topic
        rec.stop()


@pytest.mark.slow
def test_recorded_equals_published(gw: tuple[Gateway, int], tmp_path: Path) -> None:
    _, port = gw
    msgs = messages(400)
    path = tmp_path / "run.mcap"
    record_in_process(port, path, msgs)
    got = read_back(path)
    events = got.pop("/_gateway/events")
    assert got == expected(msgs)  # every message, in order, field for field
    assert [e.source for e in events] == ["/control/cmd_vel"] * 50
    assert all(e.code == "unavailable" for e in events)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        # the statistics count them too (the gateway's own periodic topics, which a slow
        # run may catch once, are not what was published here)
        counts = summary.statistics.channel_message_counts
        ours = [c.id for c in summary.channels.values() if c.topic in TYPES]
        assert sum(counts.get(i, 0) for i in ours) == len(msgs) + len(events)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["robot_gateway"]["clock"] == "wall"
    assert not (tmp_path / "run.mcap.part").exists()


@pytest.mark.slow
def test_play_publishes_what_was_recorded(gw: tuple[Gateway, int], tmp_path: Path) -> None:
    _, port = gw
    msgs = messages(200)
    path = tmp_path / "run.mcap"
    record_in_process(port, path, msgs)
    want = read_back(path)
    got: dict[str, list[Any]] = {}
    lock = threading.Lock()

    def on(sample: zenoh.Sample) -> None:
        topic = "/" + str(sample.key_expr).removeprefix("replay/")
        body = sample.payload.to_bytes()
        assert str(sample.encoding).startswith("application/msgpack")
        with lock:
            got.setdefault(topic, []).append(CODEC.decode(body, TYPES[topic], "msgpack"))

    with Node.open(mode="client", connect=[locator(port)]) as node:
        subs = [node.session.declare_subscriber(f"replay{t}", on) for t in TYPES]
        out = rgw("play", str(path), "-e", locator(port), "--rate", "50")
        assert out.returncode == 0, out.stderr
        assert "Traceback" not in out.stderr
        assert "command messages not replayed" in out.stderr
        commands = want.pop("/control/cmd_vel")
        assert wait_until(
            lambda: {t: len(v) for t, v in got.items()} == {t: len(v) for t, v in want.items()}, 10
        ), {t: len(v) for t, v in got.items()}
        assert got == want  # message for message; no command without --commands
        got.clear()
        out = rgw(
            "play",
            str(path),
            "-e",
            locator(port),
            "--rate",
            "50",
            "--commands",
            "--topics",
            "/control/cmd_vel",
        )
        assert out.returncode == 0, out.stderr
        assert wait_until(lambda: len(got.get("/control/cmd_vel", [])) == len(commands), 10)
        assert got == {"/control/cmd_vel": commands}
        for s in subs:
            s.undeclare()
    # the gateway's own namespace has a live robot: refused, nothing sent
    out = rgw("play", str(path), "-e", locator(port), "--namespace", "")
    assert out.returncode != 0
    assert "a live robot (none) is serving the root namespace" in out.stderr
    info = rgw("play", "--info", str(path))
    assert info.returncode == 0, info.stderr
    assert "complete" in info.stdout and "/feedback/joint_sim" in info.stdout
    for topic, n in (("/feedback/joint_sim", 200), ("/control/cmd_vel", len(commands))):
        assert re.search(rf"{topic}\s+{n}\s", info.stdout), info.stdout


def test_bad_names_and_existing_files(
    gw: tuple[Gateway, int], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, port = gw

    def refused(*args: str) -> str:
        """Run ``rgw ARGS`` in this process: it exits 2 (nothing done) and says why."""
        assert main(list(args)) == 2
        return capsys.readouterr().err

    ep = ("-e", locator(port), "--timeout", "10")
    msg = refused("record", "/feedback/jiont", "-o", str(tmp_path / "a.mcap"), *ep)
    assert "'/feedback/jiont' is not a topic" in msg and "'/feedback/joint'" in msg
    msg = refused("record", "/map_manager/get_map_list", "-o", str(tmp_path / "a.mcap"), *ep)
    assert "is a service" in msg
    assert not any(tmp_path.glob("a.mcap*"))  # refused before anything was written
    existing = tmp_path / "keep.mcap"
    existing.write_bytes(b"mine")
    assert "exists; use --overwrite" in refused("record", "-o", str(existing), *ep)
    assert existing.read_bytes() == b"mine"
    assert "is not an MCAP file" in refused("play", "--info", str(existing))
    assert "no such file" in refused("play", str(tmp_path / "missing.mcap"))
    assert "is a folder" in refused("play", str(tmp_path))


@pytest.mark.slow
def test_damaged_files_give_a_clear_message(gw: tuple[Gateway, int], tmp_path: Path) -> None:
    _, port = gw
    good = tmp_path / "good.mcap"
    record_in_process(port, good, messages(3000), chunk=50_000)  # many chunks
    data = good.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    info = rgw("play", "--info", str(cut))
    assert info.returncode == 1 and "Traceback" not in info.stderr + info.stdout
    assert "ends early" in info.stdout
    out = rgw("play", str(cut), "-e", locator(port), "--rate", "100")
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "ends early" in out.stderr and "played " in out.stderr


@pytest.mark.slow
def test_full_disk_stops_cleanly_and_the_file_stays_readable(
    gw: tuple[Gateway, int], tmp_path: Path
) -> None:
    """A file size limit makes writes fail as a full disk does (EFBIG instead of ENOSPC)."""
    _, port = gw
    path = tmp_path / "full.mcap"
    limit = 300_000

    def small_disk() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cli.main",
            "record",
            "-o",
            str(path),
            "-e",
            locator(port),
            "--compression",
            "none",
        ],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=small_disk,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
    )
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert line.startswith("recording "), line
        stop = threading.Event()

        def feed() -> None:  # about 60 kB/s of JSON: a chunk a second, five fit
            batch = messages(10)
            with Node.open(mode="client", connect=[locator(port)]) as node:
                pubs = {k: node.session.declare_publisher(k) for k, _ in batch}
                while not stop.wait(0.04):
                    for k, m in batch:
                        pubs[k].put(CODEC.encode(m, "msgpack"))

        t = threading.Thread(target=feed, daemon=True)
        t.start()
        try:
            rc = proc.wait(timeout=60)
        finally:
            stop.set()
            t.join(timeout=30)
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stderr is not None:
            proc.stderr.close()
    assert rc == 1, err
    assert "the disk is full" in err and "Traceback" not in err
    assert path.exists() and path.stat().st_size <= limit
    with path.open("rb") as f:  # every record complete: the reader gets to the end
        n = sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages())
    assert n > 0
    assert f"({n} messages)" in err
    info = rgw("play", "--info", str(path))
    assert info.returncode == 0, info.stdout + info.stderr
    assert f"{n:,} on" in info.stdout


@pytest.mark.slow
def test_a_gateway_that_goes_away_ends_the_recording(tmp_path: Path) -> None:
    """`rgw record --duration 120` on a gateway killed mid-recording (by its pid): the
    recorder says so at once and exits NO_GATEWAY, its file closed and readable to the end."""
    gw = GatewayProcess(free_port(), tmp_path)
    path = tmp_path / "lost.mcap"
    proc = None
    try:
        gw.wait_ready()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "cli.main",
                "record",
                "-o",
                str(path),
                "-e",
                gw.locator,
                "--duration",
                "120",
            ],
            cwd=ROOT,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert line.startswith("recording "), line + proc.stderr.read()
        batch = messages(10)
        with Node.open(mode="client", connect=[gw.locator]) as node:
            pubs = {k: node.session.declare_publisher(k) for k, _ in batch}
            for _ in range(30):  # about 1.5 s: a chunk or two on disk
                for k, m in batch:
                    pubs[k].put(CODEC.encode(m, "msgpack"))
                time.sleep(0.05)
        os.kill(gw.proc.pid, signal.SIGKILL)  # a crash: no goodbye
        gw.proc.wait(timeout=10)
        t = time.monotonic()
        rc = proc.wait(timeout=60)
        took = time.monotonic() - t
        err = proc.stderr.read()
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc is not None and proc.stderr is not None:
            proc.stderr.close()
        gw.stop()
    assert rc == 6, err  # NO_GATEWAY
    assert "the gateway went away" in err and "the file is closed and readable" in err
    assert "Traceback" not in err
    assert took < 20  # Zenoh's lease is 10 s; a broken link is seen at once
    with path.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None  # closed with its summary
        n = sum(1 for _ in reader.iter_messages())
    with path.open("rb") as f:  # and every record complete
        assert n == sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages())
    assert n >= 100 and f"recorded {n:,} messages" in err
    assert not path.with_name(path.name + ".part").exists()


@pytest.mark.slow
def test_record_a_simulation_in_simulated_time(tmp_path: Path) -> None:
    """`rgw record` on `rgw sim`: joints, a goal's feedback and status, the clock; times
    are simulation time and stop after --duration of it."""
    from backends.sim import SimBackend

    path = tmp_path / "sim.mcap"
    ep = locator(free_port())
    backend = SimBackend(speed=2.0)
    with Gateway(backend, listen=[ep], state_dir=tmp_path), connect(ep, timeout=20) as robot:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "cli.main",
                "record",
                "/feedback/joint",
                "/clock",
                "/control/move_robot",
                "-o",
                str(path),
                "-e",
                ep,
                "--duration",
                "2",
            ],
            cwd=ROOT,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stderr is not None
        try:
            with proc.stderr:
                line = proc.stderr.readline()
                assert line.startswith("recording 4 topics"), line + proc.stderr.read()
                t_start = backend.robot.time
                res = robot.action(
                    "/control/move_robot",
                    {"type": "MoveJoint", "motion_group": "Torso", "target": [0.02, -0.05, 0.03]},
                    timeout=60,
                )
                assert res.status == 4
                assert proc.wait(timeout=60) == 0, proc.stderr.read()
                err = proc.stderr.read()
        finally:  # a failed check must not leave the recorder running
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    by: dict[str, list[Any]] = {}
    with path.open("rb") as f:
        reader = make_reader(f)
        for _, ch, m in reader.iter_messages(log_time_order=True):
            by.setdefault(ch.topic, []).append((m.log_time, msgspec.json.decode(m.data)))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["robot_gateway"]["clock"] == "sim"
    (_, urdf), *_ = by.pop("/robot_description")  # the robot, for Foxglove and replays
    assert urdf["data"].startswith("<?xml") and 'name="LEFT_J7"' in urdf["data"]
    joints = by["/feedback/joint_sim"]
    stamps = [t for t, _ in joints]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert stamps[0] >= (t_start - 1.0) * 1e9  # simulation time, not the wall clock
    span = max(t for v in by.values() for t, _ in v) - min(t for v in by.values() for t, _ in v)
    # --duration is simulated seconds: 2 s of 200 Hz stamps span 1.995 s at least (and a
    # stop takes a cycle)
    assert 1.99e9 <= span < 3.0e9, span
    assert len(joints) <= 200 * 2.5
    if len(joints) < 0.8 * 200 * 2:
        # a loaded machine drops state-class samples on the way (docs/wire.md): then the
        # recorder says how many of which topic are missing, and the count is the file's
        said = re.search(r"rgw record: /feedback/joint\S*: ([\d,]+) of ([\d,]+) at 200 Hz", err)
        assert said is not None, err
        assert int(said[1].replace(",", "")) == len(joints) >= 0.4 * 200 * 2, err
    clocks = [c["clock"]["sec"] * 10**9 + c["clock"]["nanosec"] for _, c in by["/clock"]]
    assert all(b > a for a, b in itertools.pairwise(clocks))
    fb = by["/control/move_robot_sim/_action/feedback"]
    assert fb and all(len(d["goal_id"]) == 32 for _, d in fb)
    assert all(0.0 <= d["feedback"]["progress"] <= 1.0 for _, d in fb)
    last = by["/control/move_robot_sim/_action/status"][-1][1]["status_list"]
    assert any(s["goal_id"] == fb[0][1]["goal_id"] and s["status"] == 4 for s in last)
