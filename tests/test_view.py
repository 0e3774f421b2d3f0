"""``rgw view`` with a real third-party client: Foxglove's ``@foxglove/ws-protocol`` from
npm, in Node.js, subscribes to the view and decodes what the gateway published."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from backends import NullBackend
from gateway.client import connect
from gateway.server import Gateway
from gateway.transport import CODEC, Node
from gateway.view import FoxgloveView
from schemas import Event, Header, JointState, LaserScan, Time

from .conftest import ROOT, free_port, locator, wait_until

NPM_PACKAGES = ("@foxglove/ws-protocol@0.8", "ws@8")
SCRIPT = ROOT / "tests" / "js" / "foxglove_client.cjs"


@pytest.fixture(scope="session")
def node_modules() -> Path:
    """The npm client, installed once into a cache folder (CI installs it here too)."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("Node.js and npm are not installed: the Foxglove client test needs them")
    cache = Path(os.environ.get("RGW_NPM_CACHE", Path.home() / ".cache" / "robot-gateway" / "npm"))
    mods = cache / "node_modules"
    if not (mods / "@foxglove" / "ws-protocol").is_dir() or not (mods / "ws").is_dir():
        cache.mkdir(parents=True, exist_ok=True)
        out = subprocess.run(
            [
                "npm",
                "install",
                "--prefix",
                str(cache),
                "--no-audit",
                "--no-fund",
                "--silent",
                *NPM_PACKAGES,
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert out.returncode == 0, f"npm install failed: {out.stderr[-2000:]}"
    return mods


@pytest.fixture
def gw(tmp_path: Path) -> Iterator[int]:
    port = free_port()
    g = Gateway(NullBackend(), listen=[locator(port)], state_dir=tmp_path)
    try:
        yield port
    finally:
        g.close()


def feed(port: int, stop: threading.Event) -> None:
    """What a robot would publish (joints, a scan, events), until stopped."""
    with Node.open(mode="client", connect=[locator(port)]) as node:
        pj = node.session.declare_publisher("feedback/joint_sim")
        ps = node.session.declare_publisher("laser_scan/front")
        pe = node.session.declare_publisher("_gateway/events")
        i = 0
        while not stop.wait(0.02):
            st = Time(sec=1, nanosec=i)
            pj.put(
                CODEC.encode(
                    JointState(
                        header=Header(stamp=st),
                        name=["NECK1", "NECK2"],
                        position=[0.25, -0.5],
                        velocity=[0.0, 0.0],
                        effort=[1.0, 2.0],
                    )
                )
            )
            ps.put(
                CODEC.encode(
                    LaserScan(
                        header=Header(stamp=st, frame_id="laser_forward_link"),
                        angle_min=-1.0,
                        angle_max=1.0,
                        angle_increment=0.5,
                        range_max=10.0,
                        ranges=[1.0, 2.0, 3.0, 4.0, 5.0],
                    )
                )
            )
            if i % 5 == 0:  # as the gateway reports a refused command
                pe.put(
                    CODEC.encode(
                        Event(
                            stamp=st,
                            level="warning",
                            source="/control/cmd_vel",
                            code="watchdog",
                            message=f"event {i}",
                        )
                    )
                )
            i += 1


@pytest.mark.slow
def test_a_foxglove_client_sees_the_robot(gw: int, node_modules: Path) -> None:
    port = gw
    stop = threading.Event()
    t = threading.Thread(target=feed, args=(port, stop), daemon=True)
    t.start()
    try:
        with (
            connect(locator(port), timeout=10) as robot,
            FoxgloveView(robot.node.session, robot.info, port=0) as view,
        ):
            assert view._subs == {}  # nothing watched: nothing taken from Zenoh
            topics = [
                "/feedback/joint_sim",
                "/_gateway/events",
                "/foxglove/log",
                "/foxglove/laser_scan/front",
            ]
            out = subprocess.run(
                ["node", str(SCRIPT), f"ws://127.0.0.1:{view.port}", "3", *topics],
                capture_output=True,
                text=True,
                timeout=60,
                env={**os.environ, "NODE_PATH": str(node_modules)},
            )
            assert out.returncode == 0, out.stdout + out.stderr
            assert wait_until(lambda: view._subs == {}, 10)  # the client left: unsubscribed
    finally:
        stop.set()
        t.join(timeout=10)
    lines = [json.loads(x) for x in out.stdout.splitlines()]
    advertised = {c["topic"]: c for line in lines for c in line.get("advertised", [])}
    assert advertised["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert advertised["/foxglove/laser_scan/front"]["schemaName"] == "foxglove.LaserScan"
    assert advertised["/feedback/joint_sim"]["schemaName"] == "sensor_msgs/msg/JointState"
    assert advertised["/feedback/joint_sim"]["encoding"] == "json"
    assert "/robot_description" in advertised and "/feedback/odom" in advertised
    msgs: dict[str, list[Any]] = {}
    for line in lines:
        if "topic" in line:
            msgs.setdefault(line["topic"], []).append(line["message"])
    assert {m["name"][0] for m in msgs["/feedback/joint_sim"]} == {"NECK1"}
    assert all(m["position"] == [0.25, -0.5] for m in msgs["/feedback/joint_sim"])
    assert all(m["source"] == "/control/cmd_vel" for m in msgs["/_gateway/events"])
    assert all(m["message"].startswith("event ") for m in msgs["/_gateway/events"])
    assert all(m["bytes"] > 0 for m in msgs["/foxglove/log"] + msgs["/foxglove/laser_scan/front"])
    assert zenoh  # the view rides on the client's Zenoh session
