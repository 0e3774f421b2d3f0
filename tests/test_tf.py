"""The gateway's frame tree on Zenoh: ``tf`` follows the joints and the base, ``tf_static``
holds the sensor frames, ``_gateway/robot_description`` the URDF; chained, the frames put
the wrist where the controller says it is."""

from __future__ import annotations

import itertools
import threading
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pinocchio as pin
import pytest

from backends.sim import SimBackend
from gateway.client import connect
from gateway.server import Gateway
from schemas import JOINT_NAMES, TFMessage

from .conftest import free_port, locator, wait_until


def se3(tf: dict[str, Any]) -> pin.SE3:
    t, r = tf["transform"]["translation"], tf["transform"]["rotation"]
    q = pin.Quaternion(r["w"], r["x"], r["y"], r["z"])
    return pin.SE3(q.toRotationMatrix(), np.array([t["x"], t["y"], t["z"]]))


@pytest.mark.slow
def test_tf_tf_static_and_the_robot_description(tmp_path: Path) -> None:
    ep = locator(free_port())
    backend = SimBackend(speed=1.0)
    got: dict[str, list[Any]] = {"tf": [], "tf_static": []}
    typed: dict[str, list[TFMessage]] = {"tf": [], "tf_static": []}
    lock = threading.Lock()

    def on(key: str) -> Any:
        def f(sample: Any) -> None:
            body = sample.payload.to_bytes()
            with lock:
                got[key].append(msgspec.msgpack.decode(body))
                # the wire is tf2_msgs/TFMessage: it decodes as the schema's (unknown
                # fields refused), and says nothing the schema does not
                typed[key].append(msgspec.msgpack.decode(body, type=TFMessage))

        return f

    with Gateway(backend, listen=[ep], state_dir=tmp_path), connect(ep, timeout=20) as robot:
        subs = [robot.node.session.declare_subscriber(k, on(k)) for k in got]
        assert wait_until(lambda: len(got["tf"]) >= 20 and got["tf_static"], 20)
        state = robot.next("/feedback/robot_server_state")
        reply = next(iter(robot.node.session.get("_gateway/robot_description?encoding=json")))
        urdf = msgspec.json.decode(reply.ok.payload.to_bytes())["data"]
        for s in subs:
            s.undeclare()
    model = pin.buildModelFromXML(urdf)
    assert all(model.existJointName(n) for n in JOINT_NAMES)

    with lock:
        moving, static = got["tf"][-1]["transforms"], got["tf_static"][-1]["transforms"]
        for key in got:
            assert [msgspec.to_builtins(m) for m in typed[key]] == got[key]
        rates = [m["transforms"][0]["header"]["stamp"] for m in got["tf"][-20:]]
    edges = {t["child_frame_id"]: t for t in moving + static}
    children = {t["child_frame_id"] for t in moving}
    # every joint's child link moves in tf; odom -> base_footprint too; sensors are static
    assert {"shank", "head", "left_flange", "right_flange", "base_footprint"} <= children
    assert edges["base_footprint"]["header"]["frame_id"] == "odom"
    assert {"laser_forward_link", "imu_chassis_link", "left_ft", "left_eye"} <= {
        t["child_frame_id"] for t in static
    }
    stamps = [s["sec"] + s["nanosec"] * 1e-9 for s in rates]
    assert all(b >= a for a, b in itertools.pairwise(stamps))  # simulation time
    assert stamps[-1] < 60.0

    def chain(frame: str) -> pin.SE3:
        out = pin.SE3.Identity()
        while frame != "base_footprint":
            e = edges[frame]
            out = se3(e) * out
            frame = e["header"]["frame_id"]
        return out

    # the robot stands still at home: the left wrist where the server state says
    ft = chain("left_ft")
    x, y, z, qw, qx, qy, qz = state.ee_pose[:7]
    assert np.allclose(ft.translation, [x, y, z], atol=1e-4)
    want = pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()
    assert np.allclose(ft.rotation, want, atol=1e-4)


@pytest.mark.slow
def test_sim_viewer_without_a_display_says_so() -> None:
    """`rgw sim --viewer` with no display: a clear message, before anything starts."""
    import os
    import subprocess
    import sys

    from .conftest import ROOT

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run(
        [sys.executable, "-m", "cli.main", "sim", "--viewer", "--listen", locator(free_port())],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert out.returncode == 8  # cannot serve (issue 26: it was 2, usage)
    assert "--viewer needs a display" in out.stderr and "rgw view" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_robot_without_a_urdf_says_so_on_the_robot_description(tmp_path: Path) -> None:
    """A backend with no frame tree and no URDF of its own (yet): the query gets an
    ``unavailable`` error naming what is missing, not silence."""
    from gateway.provider import NullBackend

    ep = locator(free_port())
    with Gateway(NullBackend(), listen=[ep], state_dir=tmp_path), connect(ep, timeout=20) as robot:
        reply = next(iter(robot.node.session.get("_gateway/robot_description?encoding=json")))
        assert reply.err is not None
        err = msgspec.json.decode(reply.err.payload.to_bytes())
        assert err["code"] == "unavailable" and "/robot_description" in err["message"]
