"""The cameras: calibration against MuJoCo's own rendering, and the 18 topics on Zenoh.

Rendering is real (MuJoCo, offscreen OpenGL through EGL, Mesa's software rasteriser
here), in this process for the calibration tests and in the renderer process the
gateway starts for the topic tests. Sizes and rates are small so the suite stays cheap.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import mujoco
import numpy as np
import pytest
import simplejpeg

from backends.sim import SimBackend, world
from backends.sim.cameras.calibration import Intrinsics, stereo_calibration
from backends.sim.cameras.model import sensor_model
from backends.sim.cameras.render import Renderer
from backends.sim.cameras.shm import SharedImages, enabled
from gateway.robot import HOME, mjcf
from gateway.robot.cameras import (
    RIG,
    TOPICS,
    CameraConfigError,
    CameraSpec,
    Rig,
    optical_rotation,
    parse_overrides,
)
from gateway.server import Gateway
from gateway.transport import CODEC, open_session
from gateway.transport.config import make_config
from schemas import JOINT_NAMES, CameraInfo, CompressedImage, Image, String, extras
from schemas.cameras import StereoCalibration

from .conftest import ROOT, free_port, locator, wait_until

# --- the rig and its calibration, as numbers -----------------------------------------


def test_intrinsics_are_mujocos_projection() -> None:
    k = Intrinsics.from_fovy(640, 480, 60.0)
    assert k.fy == pytest.approx(480 / (2 * math.tan(math.radians(30))))
    assert k.fx == k.fy  # square pixels
    assert (k.cx, k.cy) == (319.5, 239.5)  # the centre; pixel (0, 0) is the top-left one
    assert k.project(np.array([[0.0, 0.0, 2.0]])).tolist() == [[319.5, 239.5]]


def test_stereo_calibration_follows_ruling_19() -> None:
    c = stereo_calibration(Rig())
    assert c.stereo.baseline == pytest.approx(0.06)
    # x_right = R x_left + T: the left eye's origin is 6 cm to the right eye's left (-x)
    assert pytest.approx([-0.06, 0.0, 0.0], abs=1e-12) == c.stereo.T
    assert pytest.approx([1, 0, 0, 0, 1, 0, 0, 0, 1], abs=1e-12) == c.stereo.R
    doc = msgspec.json.decode(msgspec.json.encode(c))
    assert set(doc) == {"left", "right", "stereo"}
    assert set(doc["left"]) == {"width", "height", "fx", "fy", "cx", "cy", "distortion_model", "d"}
    assert doc["left"]["distortion_model"] == "plumb_bob" and doc["left"]["d"] == [0.0] * 5


def test_camera_settings_and_their_errors() -> None:
    rig = parse_overrides(["eyes=1280x720@30", "orbbec_front=@5", "resize=640x360"])
    assert (rig.camera("left_eye").width, rig.camera("right_eye").rate) == (1280, 30.0)
    assert rig.camera("orbbec_front").rate == 5.0 and rig.camera("orbbec_front").width == 640
    assert rig.resize == (640, 360)
    assert parse_overrides([]).resize == (320, 240)  # half the eyes' 640x480
    bad = {
        "left_eye": "NAME=WxH@HZ",
        "nose=640x480": "unknown camera 'nose'",
        "camera_l=8x8": "size must be 16..1920",
        "all=1920x1920": "at most 2304000 pixels",
        "camera_l=640x480@0": "rate must be in [0.1, 60]",
        "left_eye=800x600": "stereo pair must share size and rate",
        "resize=320x100": "aspect ratio",
        "resize=320x240@5": "resize takes a size only",
    }
    for item, why in bad.items():
        with pytest.raises(CameraConfigError, match=re_escape(why)):
            parse_overrides([item])


def re_escape(s: str) -> str:
    import re

    return re.escape(s)


@pytest.mark.slow
def test_rgw_sim_without_opengl_stops_at_start_and_says_how_to_fix(tmp_path: Path) -> None:
    """Cameras asked for (the default) but no OpenGL context to be had (an EGL device
    that does not exist): ``rgw sim`` ends at start-up, with the cause and both ways out,
    instead of serving silent camera topics."""
    from cli.exitcodes import CANNOT_SERVE

    env = {**os.environ, "MUJOCO_GL": "egl", "MUJOCO_EGL_DEVICE_ID": "99"}
    r = subprocess.run(
        [sys.executable, "-m", "cli.main", "sim", "--listen", locator(free_port()),
         "--state-dir", str(tmp_path)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == CANNOT_SERVE, r.stderr[-2000:]
    last = r.stderr.strip().splitlines()[-1]
    assert "the cameras cannot start" in last and "OpenGL context" in last, last
    assert "MUJOCO_EGL_DEVICE_ID" in last  # the cause, as EGL gave it
    assert "MUJOCO_GL=egl" in last and "rgw sim --no-cameras" in last  # the ways out
    # a MUJOCO_GL that MuJoCo cannot even import breaks every process, cameras or not
    env["MUJOCO_GL"] = "nonsense"
    r = subprocess.run(
        [sys.executable, "-m", "cli.main", "sim", "--no-cameras", "--listen",
         locator(free_port()), "--state-dir", str(tmp_path)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert r.returncode == CANNOT_SERVE, r.stderr[-2000:]
    last = r.stderr.strip().splitlines()[-1]
    assert "MUJOCO_GL=nonsense" in last and "set MUJOCO_GL=egl" in last, last


@pytest.mark.slow
def test_bad_camera_setting_stops_rgw_sim_at_start(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "cli.main", "sim", "--camera", "orbbec_rear=640x480@500"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode != 0
    assert "orbbec_rear=640x480@500" in r.stderr and "rate must be in" in r.stderr


# --- calibration against what MuJoCo renders -----------------------------------------

#: marker points in each camera's optical frame (m), spread over the image and all above
#: the floor for the chassis cameras (0.25 m high, 15 degrees down)
MARKERS = ((0.0, -0.1, 0.8), (0.25, -0.2, 1.2), (-0.3, -0.25, 1.5), (0.3, 0.05, 0.6))
GREEN = (0.0, 1.0, 0.0)


def _posed(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    for n in JOINT_NAMES:
        data.qpos[model.jnt_qposadr[model.joint(n).id]] = HOME[n]
    mujoco.mj_forward(model, data)
    return data


def optical_pose(
    model: mujoco.MjModel, data: mujoco.MjData, spec: CameraSpec
) -> tuple[np.ndarray, np.ndarray]:
    """The optical frame in the world, from the parent body's pose and the rig's
    documented mount (docs/frames.md), not from MuJoCo's camera."""
    b = model.body(spec.parent).id
    r_body = data.xmat[b].reshape(3, 3)
    return data.xpos[b] + r_body @ np.array(spec.pos), r_body @ optical_rotation(spec)


@pytest.fixture(scope="module")
def marked() -> Iterator[tuple[mujoco.MjModel, mujoco.MjData, Renderer, Rig]]:
    """The room with green markers at known points in front of every camera; the robot
    is moved to geom group 3 (not drawn) so that it hides no marker."""
    rig = Rig()
    plain = mujoco.MjModel.from_xml_string(mjcf(world=world.scene("room"), floating=True))
    data = _posed(plain)
    geoms = []
    for spec in rig.cameras:
        p, r = optical_pose(plain, data, spec)
        for m in MARKERS:
            w = p + r @ np.array(m)
            geoms.append(
                f'<geom type="sphere" size="0.01" pos="{w[0]} {w[1]} {w[2]}" '
                f'rgba="{GREEN[0]} {GREEN[1]} {GREEN[2]} 1" contype="0" conaffinity="0"/>'
            )
    xml = mjcf(world=world.scene("room") + "\n".join(geoms), floating=True)
    model = sensor_model(xml, rig)
    model.geom_group[model.geom_group == 1] = 3
    data = _posed(model)
    renderer = Renderer(model, rig.cameras)
    yield model, data, renderer, rig
    renderer.close()


def _centroid(rgb: np.ndarray, near: np.ndarray, half: int = 9) -> np.ndarray | None:
    u0, v0 = (round(float(x)) for x in near)
    win = rgb[max(v0 - half, 0) : v0 + half + 1, max(u0 - half, 0) : u0 + half + 1].astype(int)
    g = win[..., 1]
    mask = (g > 40) & (win[..., 0] < 0.3 * g) & (win[..., 2] < 0.3 * g)
    if mask.sum() < 3:
        return None
    vs, us = np.nonzero(mask)
    return np.array([us.mean() + max(u0 - half, 0), vs.mean() + max(v0 - half, 0)])


@pytest.mark.parametrize("name", [c.name for c in RIG])
def test_markers_land_where_the_calibration_puts_them(marked: Any, name: str) -> None:
    model, data, renderer, rig = marked
    spec = rig.camera(name)
    rgb, _ = renderer.render(data, name, spec.width, spec.height)
    assert rgb is not None
    k = Intrinsics.of(spec)
    p, r = optical_pose(model, data, spec)
    for m in MARKERS:
        # where the published K puts the marker, from its world position
        w = p + r @ np.array(m)
        expected = k.project((r.T @ (w - p))[None])[0]
        found = _centroid(rgb, expected)
        assert found is not None, f"{name}: no marker near {expected}"
        assert np.linalg.norm(found - expected) < 1.0, (name, m, found, expected)


@pytest.mark.parametrize("name", [c.name for c in RIG if c.depth is not None])
def test_depth_is_distance_along_the_optical_axis(marked: Any, name: str) -> None:
    """Depth at every pixel against MuJoCo's own ray casting through the pixel."""
    model, data, renderer, rig = marked
    spec = rig.camera(name)
    _, depth = renderer.render(data, name, spec.width, spec.height, rgb=False, depth=True)
    assert depth is not None
    k = Intrinsics.of(spec)
    p, r = optical_pose(model, data, spec)
    groups = np.array([1, 0, 1, 0, 0, 0], np.uint8)  # what the camera draws: not the robot
    rng = np.random.default_rng(7)
    us, vs = rng.integers(0, spec.width, 300), rng.integers(0, spec.height, 300)
    good = total = 0
    geomid = np.zeros(1, np.int32)
    for u, v in zip(us, vs, strict=True):
        ray = np.array([(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0])
        unit = r @ (ray / np.linalg.norm(ray))
        dist = mujoco.mj_ray(model, data, p, unit, groups, 1, -1, geomid)
        z = dist / np.linalg.norm(ray)  # planar depth: along the optical axis
        if dist < 0 or not 0.2 < z < 20.0:
            continue
        total += 1
        good += abs(depth[v, u] - z) <= 0.01 * z
    assert total > 100
    assert good >= 0.97 * total, f"{name}: {good}/{total} pixels within 1 %"


def test_depth_of_a_wall_at_a_known_distance(marked: Any) -> None:
    """The front chassis camera sees the front wall (x = 4.95 m) through the doorway."""
    model, data, renderer, rig = marked
    spec = rig.camera("orbbec_front")
    _, depth = renderer.render(data, spec.name, spec.width, spec.height, rgb=False, depth=True)
    assert depth is not None
    k = Intrinsics.of(spec)
    p, r = optical_pose(model, data, spec)
    wall_x = world.WALLS[0][1] - world.WALLS[0][3]
    for u, v in ((320, 40), (280, 60), (360, 25)):
        ray = r @ np.array([(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0])
        z = (wall_x - p[0]) / ray[0]  # the ray's optical z is 1: z is the planar depth
        assert depth[v, u] == pytest.approx(z, rel=0.01)


# --- the topics, through the gateway ------------------------------------------------

SMALL = ["all=64x48@8", "resize=32x24"]


@pytest.fixture(scope="module")
def sim_with_cameras(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, str]]:
    port = free_port()
    backend = SimBackend(speed=1.0, cameras=parse_overrides(SMALL))
    gw = Gateway(backend, listen=[locator(port)], state_dir=tmp_path_factory.mktemp("cameras"))
    try:
        assert backend.cameras is not None
        backend.cameras.wait_ready()
        yield backend, locator(port)
    finally:
        gw.close()


def test_nothing_renders_while_nobody_watches(sim_with_cameras: Any) -> None:
    backend, loc = sim_with_cameras
    feed = backend.cameras.feed
    before = int(feed._ctl[0])  # the renderer's requests for state
    time.sleep(0.5)
    assert int(feed._ctl[0]) == before, "the renderer asked for state with nobody watching"
    with open_session("client", connect=[loc]) as s:
        got: list[int] = []
        sub = s.declare_subscriber("orbbec/rear/rgb", lambda smp: got.append(1))
        assert wait_until(lambda: len(got) >= 2, timeout=30)
        sub.undeclare()

        def quiet() -> bool:  # no request for state in a whole second
            n = int(feed._ctl[0])
            time.sleep(1.0)
            return int(feed._ctl[0]) == n

        assert wait_until(quiet, timeout=20), "still rendering after the subscriber left"


def _plausible_rgb(img: Image) -> None:
    px = np.frombuffer(img.data, np.uint8).reshape(img.height, img.width, 3)
    assert px.std() > 5.0, "a blank picture"
    assert len(np.unique(px.reshape(-1, 3), axis=0)) > 10, "a constant picture"


def _plausible_depth(img: Image, lo: float, hi: float) -> None:
    mm = np.frombuffer(img.data, "<u2").reshape(img.height, img.width)
    hit = mm[mm > 0]
    # (at home the wrist cameras see their fingers, nearer than their range, and the sky)
    assert hit.size > 0.05 * mm.size, "almost no returns"
    assert hit.min() >= lo * 1000 - 1 and hit.max() <= hi * 1000 + 1
    assert hit.max() - hit.min() > 20, "a flat depth image"


def test_every_camera_topic(sim_with_cameras: Any) -> None:
    backend, loc = sim_with_cameras
    rig: Rig = backend.cameras.rig
    last: dict[str, bytes] = {}
    with open_session("client", connect=[loc]) as s:
        subs = [
            s.declare_subscriber(
                t.lstrip("/"), lambda smp, t=t: last.__setitem__(t, smp.payload.to_bytes())
            )
            for t in sorted(TOPICS)
        ]
        assert wait_until(lambda: set(last) == set(TOPICS), timeout=60), set(TOPICS) - set(last)
        for sub in subs:
            sub.undeclare()
    assert len(TOPICS) == 18  # the document's 16 and the 2 sim extras
    assert {e.name for e in extras()} <= TOPICS

    for spec in rig.cameras:
        for st in spec.streams:
            payload = last[st.topic]
            if st.kind == "info":
                info = CODEC.decode(payload, CameraInfo, "msgpack")
                k = Intrinsics.of(spec)
                assert info.header.frame_id == st.frame_id
                assert (info.width, info.height) == (spec.width, spec.height)
                assert info.k == pytest.approx(k.k) and info.p == pytest.approx(k.p())
                assert info.d == [0.0] * 5 and info.distortion_model == "plumb_bob"
                continue
            img = CODEC.decode(payload, Image, "msgpack")
            assert img.header.frame_id == st.frame_id, st.topic
            w, h = rig.resize if st.kind == "resize" else (spec.width, spec.height)
            assert (img.width, img.height) == (w, h), st.topic
            if st.kind == "depth":
                assert spec.depth is not None
                assert img.encoding == "16UC1" and img.step == 2 * w and img.is_bigendian == 0
                assert len(img.data) == img.step * h
                _plausible_depth(img, *spec.depth)
            else:
                assert img.encoding == "rgb8" and img.step == 3 * w
                assert len(img.data) == img.step * h
                _plausible_rgb(img)

    jpeg = CODEC.decode(last["/camera/kfc_compressed"], CompressedImage, "msgpack")
    assert jpeg.format == "jpeg" and jpeg.header.frame_id == "kfc_compressed"
    both = simplejpeg.decode_jpeg(jpeg.data)
    eye = rig.camera("left_eye")
    assert both.shape == (eye.height, 2 * eye.width, 3)  # left | right
    assert both.std() > 5.0

    calib = CODEC.decode(last["/camera/kfc_calib_data"], String, "msgpack")
    doc = msgspec.json.decode(calib.data, type=StereoCalibration)
    assert doc == stereo_calibration(rig)
    assert (doc.left.width, doc.left.height) == (eye.width, eye.height)


@pytest.mark.slow
def test_the_head_pairs_jpeg_comes_when_one_eye_was_watched_first(tmp_path: Path) -> None:
    """The pair's JPEG needs both eyes of one instant. An eye watched on its own runs on
    its own schedule; a JPEG subscriber that came later woke the other eye out of phase,
    the two were never due in the same round, and no JPEG came (0-1 in 4 s while the
    left eye sent 10, at 2 Hz; the check through the front gateway missed it one run in
    three)."""
    port = free_port()
    backend = SimBackend(speed=1.0, cameras=parse_overrides(["all=64x48@2", "resize=32x24"]))
    gw = Gateway(backend, listen=[locator(port)], state_dir=tmp_path)
    try:
        assert backend.cameras is not None
        backend.cameras.wait_ready()
        period = 1.0 / backend.cameras.rig.camera("left_eye").rate
        with open_session("client", connect=[locator(port)]) as s:
            left: list[float] = []
            jpegs: list[float] = []
            sub_left = s.declare_subscriber(
                "camera/left_eye", lambda smp: left.append(backend.robot.time)
            )
            assert wait_until(lambda: len(left) >= 2, timeout=30)
            # half a period after a left frame: the right eye starts out of its phase
            t_mid = left[-1] + period / 2
            assert wait_until(lambda: backend.robot.time >= t_mid, timeout=30)
            sub_jpeg = s.declare_subscriber(
                "camera/kfc_compressed", lambda smp: jpegs.append(backend.robot.time)
            )
            try:
                n = len(left)
                assert wait_until(lambda: len(jpegs) >= 3, timeout=30), (
                    f"{len(jpegs)} JPEGs while the left eye sent {len(left) - n} frames"
                )
            finally:
                sub_jpeg.undeclare()
                sub_left.undeclare()
    finally:
        gw.close()


def test_frames_doc_gives_the_rigs_poses() -> None:
    """docs/frames.md's camera table is the rig's data (wrists given in ``*_ft``)."""
    text = (ROOT / "docs" / "frames.md").read_text(encoding="utf-8")
    rows = [ln for ln in text.split("## Cameras", 1)[1].splitlines() if ln.startswith("| `")]
    seen = set()
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        spec = Rig().camera(cells[1].strip("`"))
        pos = np.array([float(x) for x in cells[3].strip("()").split(",")])
        quat = np.array([float(x) for x in cells[4].strip("()").split(",")])
        offset = np.array([0.0, 0.0, -0.06]) if cells[2].endswith("_ft`") else np.zeros(3)
        assert pos + offset == pytest.approx(np.array(spec.pos), abs=1e-9), spec.name
        x, y, z, w = quat
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.array([w, x, y, z]) / np.linalg.norm(quat))
        assert rot.reshape(3, 3) == pytest.approx(optical_rotation(spec), abs=2e-4), spec.name
        for frame in (f.strip(" `") for f in cells[0].split(",")):
            seen.add(frame.split(" ")[0].strip("`"))
    frames = {st.frame_id for c in RIG for st in c.streams} | {"kfc_compressed"}
    assert frames <= seen


def test_slow_and_latest_only_subscribers(sim_with_cameras: Any) -> None:
    """A camera subscriber that never keeps up does not hold back state: joint feedback
    keeps flowing while it blocks; a one-slot ring channel holds only the newest frame.

    Measured against the robot's own clock (the backend's, read in process, not through
    Zenoh): on a starved machine the simulation itself runs slower than real time, so a
    wall-clock window says nothing about what the subscriber was owed."""
    import zenoh

    backend, loc = sim_with_cameras

    def robot_time() -> float:
        return float(backend.now().to_seconds())

    with open_session("client", connect=[loc]) as s:
        joints: list[float] = []
        stuck = threading.Event()

        def slow(_smp: Any) -> None:
            stuck.wait(0.5)  # a subscriber far slower than the camera's rate

        subs = [
            s.declare_subscriber("feedback/joint_sim", lambda _smp: joints.append(1.0)),
            s.declare_subscriber("camera/left_eye", slow),
        ]
        ring = s.declare_subscriber("orbbec/front/rgb", zenoh.handlers.RingChannel(1))
        assert wait_until(lambda: len(joints) > 50, timeout=30)
        n0, t0 = len(joints), robot_time()
        assert wait_until(lambda: robot_time() - t0 >= 2.0, timeout=120)
        owed = 200 * (robot_time() - t0)  # /feedback/joint_sim is 200 Hz of robot time
        # half of it: the last messages of the span may still be on their way
        assert len(joints) - n0 > 0.5 * owed, "state was held back by a slow camera subscriber"
        first = ring.handler.recv()
        t_first = CODEC.decode(first.payload.to_bytes(), Image, "msgpack").header.stamp
        # 8 frames a second come meanwhile; the ring keeps the last
        assert wait_until(lambda: robot_time() - t_first.to_seconds() >= 2.0, timeout=120)
        newest = ring.handler.recv()
        assert ring.handler.try_recv() is None
        t_new = CODEC.decode(newest.payload.to_bytes(), Image, "msgpack").header.stamp
        assert t_new.to_seconds() - t_first.to_seconds() > 0.3
        stuck.set()
        for sub in [*subs, ring]:
            sub.undeclare()


# --- images through Zenoh shared memory ------------------------------------------------


def test_frames_travel_in_shared_memory_and_as_bytes_to_a_remote(sim_with_cameras: Any) -> None:
    """The renderer (its own process) writes images into its Zenoh shared-memory pool: a
    local subscriber receives the frame as a shared-memory buffer, through the gateway's
    session; a session with shared memory off (as a client on another host is) receives
    the same topic as plain bytes that the gateway copies out for it."""
    import zenoh

    backend, loc = sim_with_cameras
    assert backend.cameras.shm_pool >= 16 << 20, backend.cameras.describe()
    remote = make_config("client", connect=[loc])
    remote.insert_json5("transport/shared_memory/enabled", "false")
    got: dict[str, list[tuple[bool, bytes]]] = {"local": [], "remote": []}

    def on(where: str) -> Any:
        def f(smp: Any) -> None:
            got[where].append((smp.payload.as_shm() is not None, smp.payload.to_bytes()))

        return f

    with open_session("client", connect=[loc]) as s, zenoh.open(remote) as r:
        subs = [
            s.declare_subscriber("orbbec/front/depth", on("local")),
            r.declare_subscriber("orbbec/front/depth", on("remote")),
        ]
        assert wait_until(lambda: min(map(len, got.values())) >= 2, timeout=30), got.keys()
        for sub in subs:
            sub.undeclare()
    spec = backend.cameras.rig.camera("orbbec_front")
    for where, in_shm in (("local", True), ("remote", False)):
        for mapped, payload in got[where]:
            assert mapped is in_shm, where
            img = CODEC.decode(payload, Image, "msgpack")
            assert (img.width, img.height, img.encoding) == (spec.width, spec.height, "16UC1")
            _plausible_depth(img, *spec.depth)


def test_a_full_shared_memory_pool_falls_back_to_bytes() -> None:
    """Allocation never waits: a frame that does not fit goes out as plain bytes."""
    import zenoh

    pool = SharedImages(1 << 20)
    small = pool.wrap(b"x" * 4096)
    assert not isinstance(small, bytes) and pool.sent == 1
    big = b"y" * (2 << 20)
    assert pool.wrap(big) is big and pool.fallbacks == 1
    off = zenoh.Config()
    assert enabled(off)  # Zenoh's default
    off.insert_json5("transport/shared_memory/enabled", "false")
    assert not enabled(off) and SharedImages.open(off, 1 << 20) is None


@pytest.mark.slow
def test_a_dead_renderer_is_told_on_info_and_events(tmp_path: Path) -> None:
    """The renderer dies (here: killed, as a crash or the OOM killer would): the camera
    topics turn unavailable on ``_gateway/info`` and an event says why, while the rest
    of the robot goes on being served."""
    from gateway.client import connect
    from schemas import Event, GatewayInfo

    port = free_port()
    backend = SimBackend(speed=1.0, cameras=parse_overrides(SMALL))
    gw = Gateway(backend, listen=[locator(port)], state_dir=tmp_path)
    try:
        assert backend.cameras is not None and backend.cameras.proc is not None
        backend.cameras.wait_ready()
        with connect(locator(port), timeout=10.0) as robot:

            def cameras_available() -> set[bool]:
                info = robot.node.query("_gateway/info", GatewayInfo)
                return {e.available for e in info.endpoints if e.plain_name in TOPICS}

            assert cameras_available() == {True}
            events: list[Event] = []
            with robot.events(events.append):
                backend.cameras.proc.kill()  # the gateway's own child, by its pid
                assert wait_until(lambda: cameras_available() == {False}, timeout=10)
                assert wait_until(lambda: any(e.code == "unavailable" for e in events), 10)
            e = next(e for e in events if e.code == "unavailable")
            assert "renderer exited unexpectedly" in e.message and e.source.startswith("/camera")
            info = robot.node.query("_gateway/info", GatewayInfo)
            avail = {e.plain_name: e.available for e in info.endpoints}
            assert avail["/control/cmd_vel"] and avail["/feedback/joint"]
    finally:
        gw.close()
