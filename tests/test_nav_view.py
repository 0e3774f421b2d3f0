"""Navigation a user can watch, through a real gateway on the real physics: the map, the
frame tree, the navigation's status and path and the simulator's truth on ``rgw echo``
and in the SDK; ``rgw nav goto`` and ``rgw nav localize``; ``rgw map show``; and the
map and the path in a third-party Foxglove client of ``rgw view``."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from backends.navstack.charging_pose import ChargingPose, ChargingPoses
from backends.navstack.map_store import MapStore
from backends.navstack.se2 import yaw_of_quaternion
from backends.sim import SimBackend
from cli import exitcodes
from gateway.client import EndpointUnavailable, Robot, UnknownName, connect
from gateway.server import Gateway
from schemas import NavigationStatus, OccupancyGrid, PoseStamped, TFMessage

from .conftest import ROOT, free_port, locator, wait_until
from .test_view import SCRIPT, node_modules  # noqa: F401  (the npm client, installed once)

#: goals and rgw subprocesses on an unpaced simulator: minutes beside CPU hogs
pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


@dataclass
class Sim:
    b: SimBackend
    robot: Robot
    endpoint: str
    state: Path


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sim]:
    port = free_port()
    state = tmp_path_factory.mktemp("state")
    b = SimBackend(speed=0.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=state)
    try:
        with connect(locator(port), timeout=30) as robot:
            yield Sim(b, robot, locator(port), state)
    finally:
        gw.close()


def rgw(*args: str, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def truth(robot: Robot) -> tuple[float, float, float]:
    p = robot.next("_sim/ground_truth", timeout=30).pose
    q = p.orientation
    return p.position.x, p.position.y, yaw_of_quaternion(q.x, q.y, q.z, q.w)


def test_the_gateways_own_topics_on_echo_and_in_the_sdk(sim: Sim) -> None:
    robot = sim.robot
    assert {"/map", "/tf", "/tf_static", "_gateway/navigation", "_gateway/navigation/path",
            "_sim/ground_truth", "/clock", "_gateway/events"} <= set(robot.info.topics)  # fmt: skip
    grid = robot.next("/map", timeout=30)
    assert isinstance(grid, OccupancyGrid) and grid.header.frame_id == "map"
    assert grid.info.width * grid.info.height == len(grid.data) > 1000
    gt = robot.next("/_sim/ground_truth", timeout=30)  # with or without the slash
    assert isinstance(gt, PoseStamped) and gt.header.frame_id == "world"
    tf = robot.next("/tf", timeout=30, where=lambda m: any(
        t.child_frame_id == "odom" for t in m.transforms))  # fmt: skip
    assert isinstance(tf, TFMessage)
    with pytest.raises(UnknownName, match="did you mean /map") as e:
        robot.subscribe("/mapp")
    assert isinstance(e.value, KeyError) and e.value.code == "unknown_name"

    width = rgw("echo", "/map", "--once", "--field", "info.width", "-e", sim.endpoint)
    assert width.returncode == 0, width.stderr
    assert int(width.stdout) == grid.info.width
    frame = rgw("echo", "_sim/ground_truth", "--once", "--field", "header.frame_id",
                "-e", sim.endpoint)  # fmt: skip
    assert frame.returncode == 0 and frame.stdout.strip().strip('"') == "world", frame.stderr
    bad = rgw("echo", "_gateway/navigation", "--field", "stat", "-e", sim.endpoint)
    assert bad.returncode == exitcodes.USAGE and "has no field 'stat'" in bad.stderr


def test_a_gateway_without_navigation_says_so(tmp_path: Path) -> None:
    port = free_port()
    gw = Gateway(SimBackend(speed=0.0, navigation=False), listen=[locator(port)],
                 state_dir=tmp_path)  # fmt: skip
    try:
        with connect(locator(port), timeout=30) as robot:
            assert "/map" not in robot.info.topics and "_sim/ground_truth" in robot.info.topics
            with pytest.raises(EndpointUnavailable, match="does not publish it"):
                robot.subscribe("/map")
        out = rgw("echo", "/map", "--once", "-e", locator(port), timeout=60)
        assert out.returncode == exitcodes.UNAVAILABLE and "does not publish it" in out.stderr
    finally:
        gw.close()


def test_rgw_nav_goto_and_localize(sim: Sim) -> None:
    robot = sim.robot
    states: list[NavigationStatus] = []
    sub = robot.subscribe("_gateway/navigation", states.append)
    try:
        out = rgw("nav", "goto", "0.6", "0.4", "30", "--deg", "-e", sim.endpoint)
    finally:
        sub.close()
    assert out.returncode == exitcodes.OK, out.stdout + out.stderr
    assert "reached" in out.stdout and "m to go" in out.stderr
    assert states and states[-1].state == "reached" and states[-1].source == "nav2_pose"
    assert re.fullmatch(r"by localization [\d.]+ cm and [\d.]+ deg from the goal",
                        states[-1].reason), states[-1].reason  # fmt: skip
    assert states[-1].reason in out.stdout
    x, y, _ = truth(robot)
    assert math.hypot(x - 0.6, y - 0.4) < 0.15

    inside_the_wall = rgw("nav", "goto", "-3.6", "0", "0", "-e", sim.endpoint)
    assert inside_the_wall.returncode == exitcodes.FAILED, inside_the_wall.stderr
    assert "failed" in inside_the_wall.stdout

    # a wrong guess held tight (1 m off, 1 cm and 0.5 deg) takes effect: the estimate is
    # there; then the truth with the default covariance, as the README's recipe does
    x, y, yaw = truth(robot)
    for gx, gy, sigmas in ((x + 1.0, y, ["--sigma-xy", "0.01", "--sigma-yaw", "0.5"]),
                           (x, y, [])):  # fmt: skip
        loc = rgw("nav", "localize", f"{gx}", f"{gy}", f"{yaw}", *sigmas, "-e", sim.endpoint)
        assert loc.returncode == exitcodes.OK and "relocalized at" in loc.stdout, loc.stderr

        def near(gx: float = gx, gy: float = gy) -> bool:
            p = robot.next("/feedback/chassis_pose", timeout=30).pose.position
            return math.hypot(p.x - gx, p.y - gy) < 0.06

        assert wait_until(near, 30, interval=0.1), (gx, gy)
    bad = rgw("nav", "localize", "0", "0", "0", "--sigma-xy", "0", "-e", sim.endpoint)
    assert bad.returncode == exitcodes.USAGE and "--sigma-xy" in bad.stderr


def test_rgw_map_show(sim: Sim, tmp_path: Path) -> None:
    grid = MapStore(sim.state / "maps", tidy=False).load("room")  # the room, as seeded
    folder = tmp_path / "maps"
    folder.mkdir()
    MapStore(folder).save("lab", grid)
    ChargingPoses(folder).save(grid, ChargingPose("lab", (1.0, -1.0, math.pi / 2),
                                                   (1.0, -1.5, 0.0, 1.0), 1.0))  # fmt: skip
    png = tmp_path / "lab.png"
    out = rgw("map", "show", "lab", "-o", str(png), "--map-dir", str(folder), timeout=60)
    assert out.returncode == 0 and "the charging pose" in out.stdout, out.stderr
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[:2] == (grid.height * 4, grid.width * 4)
    green = np.argwhere((img[..., 1] > 150) & (img[..., 0] < 50))
    row, col = green.mean(axis=0) / 4  # cells, row 0 at the top
    ox, oy, _ = grid.origin
    assert abs(ox + col * grid.resolution - 1.0) < 0.2
    # the arrow's middle is 0.1 m ahead of the pose
    assert abs(oy + (grid.height - row) * grid.resolution - (-1.0 + 0.1)) < 0.2
    assert (img == 0).all(axis=-1).sum() > 1000  # the walls, black

    live = tmp_path / "room.png"
    out = rgw("map", "show", "room", "-o", str(live), "-e", sim.endpoint, timeout=60)
    assert out.returncode == 0 and "the robot" in out.stdout, out.stderr
    img = np.asarray(Image.open(live).convert("RGB"))
    assert ((img[..., 2] > 200) & (img[..., 0] < 50)).sum() > 20  # the robot, blue
    missing = rgw("map", "show", "nope", "-o", str(live), "--map-dir", str(folder), timeout=60)
    assert missing.returncode == exitcodes.UNAVAILABLE and "lab" in missing.stderr
    escape = rgw("map", "show", "../x", "-o", str(live), "--map-dir", str(folder), timeout=60)
    assert escape.returncode == exitcodes.USAGE


def test_a_foxglove_client_sees_the_map_and_the_path(
    sim: Sim,
    node_modules: Path,  # noqa: F811
) -> None:
    """The map and a goal's path reach a third-party client of ``rgw view``: as JSON, and
    as the Grid and PosesInFrame that Foxglove's 3D panel draws."""
    from gateway.view import FoxgloveView

    robot = sim.robot
    with FoxgloveView(robot.node.session, robot.info, port=0) as view:
        topics = ["/map", "/foxglove/map", "/foxglove/path", "/_gateway/navigation"]
        client = subprocess.Popen(
            ["node", str(SCRIPT), f"ws://127.0.0.1:{view.port}", "1", *topics],
            stdout=subprocess.PIPE,
            text=True,
            # the path comes once the goal is planned, after the view has subscribed:
            # in two full runs (load 5 and 17) it was not there 20 s after the start
            env={
                **os.environ,
                "NODE_PATH": str(node_modules),
                "FOXGLOVE_CLIENT_TIMEOUT_S": "100",
            },
        )
        states: list[NavigationStatus] = []
        watch = robot.subscribe("_gateway/navigation", states.append)
        try:
            assert client.stdout is not None
            first = json.loads(client.stdout.readline())  # subscribed from here on
            assert "advertised" in first, first
            assert wait_until(lambda: "_gateway/navigation/path" in view._subs, 20)
            x, y, _ = truth(robot)
            # the goal is canceled once the client has its path: this test is the view's
            with robot.base.navigate_to(x + 0.5 * (1 if x < 1.0 else -1), y, 0.0):
                rest, _ = client.communicate(timeout=120)
        finally:
            watch.close()
            if client.poll() is None:
                client.kill()
                client.wait()
        # the goal's own account too: a goal that failed has no path to show
        ends = [(m.state, m.reason) for m in states if m.state in ("reached", "failed")]
        assert client.returncode == 0, (ends, rest)
    lines = [first] + [json.loads(x) for x in rest.splitlines()]
    advertised = {c["topic"]: c for c in first["advertised"]}
    assert advertised["/foxglove/map"]["schemaName"] == "foxglove.Grid"
    assert advertised["/foxglove/path"]["schemaName"] == "foxglove.PosesInFrame"
    assert advertised["/map"]["schemaName"] == "nav_msgs/msg/OccupancyGrid"
    msgs = {line["topic"]: line["message"] for line in lines if "topic" in line}
    grid = msgs["/map"]
    w, h = grid["info"]["width"], grid["info"]["height"]
    assert w * h == len(grid["data"]) > 1000 and grid["header"]["frame_id"] == "map"
    assert {0, 100} <= set(grid["data"])  # free floor and walls
    assert msgs["/foxglove/map"]["bytes"] >= 4 * w * h  # one RGBA cell per map cell
    assert msgs["/foxglove/path"]["bytes"] > 0
    assert msgs["/_gateway/navigation"]["source"] == "nav2_pose"


def test_a_client_that_subscribes_during_a_goal_gets_its_path(sim: Sim) -> None:
    """The path is published when planned and again each second of the robot's time
    while the goal runs: a view opened mid-goal draws it (as Nav2's ``/plan`` is
    published at each replanning)."""
    robot = sim.robot
    x, y, _ = truth(robot)
    gx = x + 1.5 * (1 if x < 0.5 else -1)
    nav = robot.base.navigate_to(gx, y, 0.0)
    try:
        robot.next("_gateway/navigation", timeout=60, where=lambda m: m.state == "driving")
        t0 = robot.next("/clock", timeout=30).clock
        path = robot.next("_gateway/navigation/path", timeout=60)
        t1 = robot.next("/clock", timeout=30).clock
        status = robot.next("_gateway/navigation", timeout=30)
    finally:
        nav.cancel()
    assert status.state in ("driving", "recovering"), status  # it came while the goal ran
    assert (t1.sec + 1e-9 * t1.nanosec) - (t0.sec + 1e-9 * t0.nanosec) < 2.5
    end = path.poses[-1].pose.position
    assert path.header.frame_id == "map" and math.hypot(end.x - gx, end.y - y) < 0.1
