"""Episodes of a robot someone else drives: the SDK's DemoRecorder (start, stop,
discard), ``rgw demo record --duration``, and ``rgw demo from-mcap`` on a recording of
``rgw record``. The action is what was commanded on the command topics."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from backends.sim import SimBackend
from gateway.client import Robot, connect
from gateway.demo.recorder import DemoRecorder, RecorderError
from gateway.server import Gateway

from .conftest import ROOT, free_port, locator
from .sim_helpers import sim_wait

pytestmark = pytest.mark.slow
NECK1, RIGHT_GRIPPER = 4, 21  # in the grippers layout


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, Robot, str]]:
    port = free_port()
    b = SimBackend(scene="grasp", end_effector="grippers", speed=1.0, navigation=False)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path_factory.mktemp("rec"))
    try:
        with connect(locator(port), timeout=20) as robot:
            yield b, robot, locator(port)
    finally:
        gw.close()


def rgw(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip


def frames(root: Path, episode: int) -> dict[str, np.ndarray]:
    t = pq.read_table(root / f"data/chunk-000/file-{episode:03d}.parquet")
    return {
        k: np.stack(t.column(k).to_numpy(zero_copy_only=False))
        for k in ("observation.state", "action")
    } | {"robot_time": np.asarray(t.column("observation.robot_time"))}


def test_the_sdk_records_what_was_commanded(
    sim: tuple[SimBackend, Robot, str], tmp_path: Path
) -> None:
    b, robot, _ = sim
    rec = DemoRecorder(robot, tmp_path / "ds", fps=30, task="turn the head")
    try:
        assert rec.start() == 0
        with pytest.raises(RecorderError, match="being recorded"):
            rec.start()
        sim_wait(b, 0.3)
        t_cmd = b.robot.time
        robot.publish("/control/joint_position", {"name": ["NECK1"], "position": [0.3]})
        robot.publish("/control/gripper/right", {"position": [40]})
        sim_wait(b, 1.0)
        assert rec.stop() == 0
        rec.start("discard me")
        sim_wait(b, 0.2)
        rec.discard()
        with pytest.raises(RecorderError, match="no episode"):
            rec.stop()
    finally:
        rec.close()
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["total_episodes"] == 1 and info["total_tasks"] == 1
    f = frames(tmp_path / "ds", 0)
    n = len(f["action"])
    assert 30 <= n <= 60  # 1.3 s of robot time at 30 fps, from a late start
    # frames 1/30 s apart on the robot's clock (the feedback's 5 ms grid); where the
    # loaded machine dropped feedback samples, the next one stands in (never earlier)
    steps = np.diff(f["robot_time"])
    assert np.all(steps >= 0) and np.mean(np.abs(steps - 1 / 30) < 0.011) > 0.8, steps
    # before the command the action is the state (held); after it, the target sent. A
    # frame's state is the newest feedback the recorder had, which on a loaded machine
    # is older than the command it knows of: a margin either side (a frame is 33 ms)
    before, after = f["robot_time"] < t_cmd - 0.15, f["robot_time"] > t_cmd + 0.1
    assert before.any() and after.any()
    assert np.allclose(f["action"][before, NECK1], f["observation.state"][before, NECK1])
    assert np.allclose(f["action"][after, NECK1], 0.3)
    assert np.allclose(f["action"][after, RIGHT_GRIPPER], 40)
    assert f["observation.state"][-1, NECK1] == pytest.approx(0.3, abs=0.02)
    assert not (tmp_path / "ds/data/chunk-000/file-001.parquet").exists()  # discarded
    robot.publish("/control/joint_position", {"name": ["NECK1"], "position": [0.0]})


def test_record_and_from_mcap_commands(sim: tuple[SimBackend, Robot, str], tmp_path: Path) -> None:
    b, robot, loc = sim
    out = tmp_path / "ds"
    done = rgw("demo", "record", str(out), "--task", "hold still", "--duration", "0.5",
               "--episodes", "2", "-e", loc)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("saved") == 2, done.stderr
    info = json.loads((out / "meta/info.json").read_text())
    assert info["total_episodes"] == 2 and 28 <= info["total_frames"] <= 36
    # a recording of the same robot while the head turns, then converted
    mcap = tmp_path / "run.mcap"
    stop = threading.Event()

    def turn() -> None:  # late enough for rgw record's start on a loaded machine
        sim_wait(b, 2.0)
        robot.publish("/control/joint_position", {"name": ["NECK1"], "position": [-0.2]})

    threading.Thread(target=turn, daemon=True).start()
    recorded = rgw("record", "-o", str(mcap), "--duration", "3", "-e", loc)
    stop.set()
    assert recorded.returncode == 0, recorded.stderr
    conv = rgw("demo", "from-mcap", str(mcap), str(out), "--task", "turn the head")
    assert conv.returncode == 0, conv.stderr
    info = json.loads((out / "meta/info.json").read_text())
    assert info["total_episodes"] == 3 and info["total_tasks"] == 2
    f = frames(out, 2)
    assert 80 <= len(f["action"]) <= 100  # the 3 s recorded (and its edges) at 30 fps
    assert np.allclose(f["action"][-5:, NECK1], -0.2)  # the recorded command
    # until the command the action is the state (held)
    held = ~np.isclose(f["action"][:, NECK1], -0.2)
    assert held[:3].all(), f["action"][:10, NECK1]
    assert np.allclose(f["action"][held, NECK1], f["observation.state"][held, NECK1])
    bad = rgw("demo", "from-mcap", str(tmp_path / "none.mcap"), str(out), "--task", "x")
    assert bad.returncode == 2 and "none.mcap" in bad.stderr
    robot.publish("/control/joint_position", {"name": ["NECK1"], "position": [0.0]})
