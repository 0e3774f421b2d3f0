"""The cameras: render time, JPEG, idle cost, streams under load, frame latency.

    python bench/cameras.py [--seconds 10] [--only render,jpeg,idle,streams]
        [--transports shm,zenoh,off] [--rounds 2]

* render: one frame per camera and size (colour, and colour + depth in one pass), in
  this process with MuJoCo on offscreen OpenGL (``MUJOCO_GL``, default egl): wall and
  CPU time;
* facets (not in the default set): an eye and a chassis camera with round shapes
  tessellated each way of ``--facets`` (MuJoCo's default 28x16, the renderer's 16x8);
* jpeg: simplejpeg's encode of the stereo pair side by side (1280x480, quality 85);
* idle: CPU seconds per wall second of ``rgw sim --no-cameras`` and ``rgw sim`` (its
  renderer process included), side by side in the same run, nobody subscribed;
* streams: ``rgw sim``'s loop in this process (SimBackend, real time) while a client in
  another process subscribes to the four head and chassis colour streams at 640x480 and
  15 Hz: each stream's rate, the frame latency (the attachment's capture time to
  arrival) and the control loop's p99 (as bench/control.py measures it: read,
  controller, write), against windows with nobody watching before and after; and the
  renderer's own profile (``RGW_CAMERA_PROFILE``: time per stage, its CPU per frame).
  ``--transports shm,zenoh,off --rounds 2`` compares how images travel, interleaved.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import simplejpeg

from backends.sim import SimBackend, world
from backends.sim.cameras.model import sensor_model
from backends.sim.cameras.render import Renderer
from bench.common import machine
from gateway.robot import HOME, mjcf
from gateway.robot.cameras import parse_overrides
from gateway.server import Gateway
from schemas import JOINT_NAMES

ROOT = Path(__file__).resolve().parent.parent
COLOUR4 = ("camera/left_eye", "camera/right_eye", "orbbec/front/rgb", "orbbec/rear/rgb")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _posed_renderer(w: int, h: int, facets: tuple[int, int] | None = None) -> tuple[Any, ...]:
    rig = parse_overrides([f"all={w}x{h}@15"])
    model = sensor_model(mjcf(world=world.scene("room"), floating=True), rig)
    if facets is not None:  # before the GL context: MuJoCo builds its shapes there
        model.vis.quality.numslices, model.vis.quality.numstacks = facets
    data = mujoco.MjData(model)
    for n in JOINT_NAMES:
        data.qpos[model.jnt_qposadr[model.joint(n).id]] = HOME[n]
    mujoco.mj_forward(model, data)
    return rig, data, Renderer(model, rig.cameras)


def render(sizes: list[tuple[int, int]], frames: int = 15) -> None:
    """Wall time per frame, and CPU time (this process, llvmpipe's threads included)."""
    print("## render (median ms per frame: wall / CPU)")
    for w, h in sizes:
        rig, data, r = _posed_renderer(w, h)
        for c in rig.cameras:
            colour: list[tuple[float, float]] = []
            both: list[tuple[float, float]] = []
            for _ in range(frames):
                t, p = time.perf_counter(), time.process_time()
                r.render(data, c.name, w, h, rgb=True, depth=False)
                colour.append((time.perf_counter() - t, time.process_time() - p))
                if c.depth is not None:
                    t, p = time.perf_counter(), time.process_time()
                    r.render(data, c.name, w, h, rgb=True, depth=True)
                    both.append((time.perf_counter() - t, time.process_time() - p))
            extra = f", colour+depth {_ms(both)}" if both else ""
            print(f"{w}x{h} {c.name:13s} colour {_ms(colour)}{extra}")
        r.close()


def _ms(xs: list[tuple[float, float]]) -> str:
    a = np.asarray(xs) * 1e3
    return f"{np.median(a[:, 0]):5.1f} / {np.median(a[:, 1]):5.1f}"


def facets(options: list[tuple[int, int]], rounds: int = 4, frames: int = 10) -> None:
    """The eyes and a chassis camera at 640x480 with MuJoCo's round shapes tessellated
    each way, the variants interleaved round by round (same machine load)."""
    print("## facets (slices x stacks): median ms per 640x480 colour frame, wall / CPU")
    res: dict[tuple[tuple[int, int], str], list[tuple[float, float]]] = {}
    for _ in range(rounds):
        for f in options:
            _, data, r = _posed_renderer(640, 480, f)
            for name in ("left_eye", "orbbec_front"):
                for _ in range(frames):
                    t, p = time.perf_counter(), time.process_time()
                    r.render(data, name, 640, 480)
                    res.setdefault((f, name), []).append(
                        (time.perf_counter() - t, time.process_time() - p)
                    )
            r.close()
    for (f, name), xs in res.items():
        print(f"{f[0]:2d} x {f[1]:2d} {name:13s} {_ms(xs)}")


def jpeg(frames: int = 30) -> None:
    rig = parse_overrides([])
    model = sensor_model(mjcf(world=world.scene("room"), floating=True), rig)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    r = Renderer(model, rig.cameras)
    left = r.render(data, "left_eye", 640, 480)[0]
    assert left is not None
    left = left.copy()
    right = r.render(data, "right_eye", 640, 480)[0]
    both = np.hstack([left, right])
    ts = []
    for _ in range(frames):
        t = time.perf_counter()
        out = simplejpeg.encode_jpeg(both, quality=85, colorspace="RGB")
        ts.append(time.perf_counter() - t)
    r.close()
    print(
        f"## jpeg: 1280x480 side by side, quality 85: median {np.median(ts) * 1e3:.1f} ms, "
        f"{len(out) / 1024:.0f} KiB"
    )


def _cpu(pid: int) -> float:
    import psutil

    p = psutil.Process(pid)
    total = sum(p.cpu_times()[:2])
    for c in p.children(recursive=True):
        with contextlib.suppress(psutil.NoSuchProcess):
            total += sum(c.cpu_times()[:2])
    return total


def idle(seconds: float) -> None:
    """Both gateways side by side, so they see the same machine load."""
    procs = {}
    with tempfile.TemporaryDirectory() as d:
        for label, extra in (("no cameras", ["--no-cameras"]), ("cameras", [])):
            port = free_port()
            procs[label] = subprocess.Popen(
                [sys.executable, "-m", "cli.main", "sim", "--listen", f"tcp/127.0.0.1:{port}",
                 "--state-dir", f"{d}/{port}", *extra],
                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )  # fmt: skip
        try:
            time.sleep(20.0)  # start-up, the renderer's included
            c0 = {k: _cpu(p.pid) for k, p in procs.items()}
            t0 = time.monotonic()
            time.sleep(seconds)
            dt = time.monotonic() - t0
            c1 = {k: _cpu(p.pid) for k, p in procs.items()}
        finally:
            for p in procs.values():
                p.terminate()
                p.wait(10)
    print(f"## idle CPU of rgw sim over {dt:.0f} s, side by side (cores; 1.0 = one core)")
    for k in procs:
        print(f"{k:11s} {(c1[k] - c0[k]) / dt:.3f}")


_SUBSCRIBER = r"""
import json, struct, sys, time, zenoh
keys = sys.argv[2:]
conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
conf.insert_json5("scouting/multicast/enabled", "false")
got = {k: [] for k in keys}
def cb(k):
    def f(s):
        now = time.time_ns()
        att = s.attachment.to_bytes() if s.attachment is not None else b""
        got[k].append((now, (now - struct.unpack("<q", att)[0]) if len(att) == 8 else 0))
    return f
with zenoh.open(conf) as s:
    subs = [s.declare_subscriber(k, cb(k)) for k in keys]
    line = sys.stdin.readline()  # "go" ... then the seconds to record
    seconds = float(sys.stdin.readline())
    for k in keys: got[k].clear()
    time.sleep(seconds)
    out = {}
    for k, v in got.items():
        lat = sorted(x[1] for x in v)
        out[k] = {"n": len(v), "rate": len(v) / seconds,
                  "lat_ms_med": lat[len(lat) // 2] / 1e6 if lat else None,
                  "lat_ms_p95": lat[int(len(lat) * 0.95)] / 1e6 if lat else None}
    print(json.dumps(out), flush=True)
"""


def _p99(xs: list[float]) -> str:
    a = np.asarray(xs) * 1e6
    return f"median {np.median(a):.0f} us, p99 {np.percentile(a, 99):.0f} us ({len(a)} cycles)"


def _zenoh_config(folder: str, transport: str) -> str | None:
    """``off``: a Zenoh configuration file with shared memory off, for the gateway and
    so for its renderer (which takes the gateway's file); otherwise Zenoh's defaults."""
    if transport != "off":
        return None
    path = Path(folder) / "no-shm.json5"
    path.write_text("{transport: {shared_memory: {enabled: false}}}\n")
    return str(path)


def streams(
    seconds: float, transport: str = "shm", nice: int = 10, size: str = "640x480", rate: int = 15
) -> None:
    """``transport``: ``shm`` (the renderer's own shared-memory pool, the default),
    ``zenoh`` (plain bytes from the renderer; Zenoh's own transport pool carries them
    locally), ``off`` (shared memory off: TCP all the way)."""
    port = free_port()
    loc = f"tcp/127.0.0.1:{port}"
    os.environ.setdefault("RGW_CAMERA_PROFILE", str(seconds))
    b = SimBackend(speed=1.0, cameras=parse_overrides([f"all={size}@{rate}"]))
    assert b.cameras is not None
    b.cameras.shared_memory = transport == "shm"
    b.cameras.nice = nice
    folder = tempfile.TemporaryDirectory()
    log = Path(folder.name) / "renderer.log"
    b.cameras.stderr = log.open("w")
    gw = Gateway(b, listen=[loc], config_file=_zenoh_config(folder.name, transport))
    load = []
    try:
        b.cameras.wait_ready()
        time.sleep(2.0)

        def window() -> list[float]:
            b.control_times = []
            time.sleep(seconds)
            out, b.control_times = b.control_times, None
            load.append(os.getloadavg()[0])
            return out

        before = window()
        sub = subprocess.Popen(
            [sys.executable, "-c", _SUBSCRIBER, loc, *COLOUR4],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert sub.stdin is not None and sub.stdout is not None
        time.sleep(5.0)  # the renderer wakes, renders, settles
        sub.stdin.write(f"go\n{seconds}\n")
        sub.stdin.flush()
        watched = window()
        stats = json.loads(sub.stdout.readline())
        sub.wait(30)
        time.sleep(3.0)
        after = window()
    finally:
        gw.close()
        b.cameras.stderr.close()
    lines = log.read_text().splitlines()
    profile = [ln.split("profile ", 1)[1] for ln in lines if "profile " in ln]
    folder.cleanup()
    print(
        f"## four colour streams, {size} @ {rate} Hz, {seconds:.0f} s windows, images: "
        f"{transport}; renderer at nice {nice}; {b.cameras.describe()}; "
        f"load average {', '.join(f'{x:.1f}' for x in load)}"
    )
    for k, v in stats.items():
        med, p95 = v["lat_ms_med"], v["lat_ms_p95"]
        lat = f"latency median {med:.0f} ms, p95 {p95:.0f} ms" if med is not None else "no frames"
        print(f"{k:18s} {v['rate']:5.1f} Hz  {lat}")
    print(f"loop, nobody watching (before): {_p99(before)}")
    print(f"loop, four streams watched:     {_p99(watched)}")
    print(f"loop, nobody watching (after):  {_p99(after)}")
    for line in profile:
        print(f"renderer {line}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--only", default="render,jpeg,idle,streams")
    ap.add_argument(
        "--transports",
        default="shm",
        help="streams: how images travel, comma-separated, run in turn: shm, zenoh, off",
    )
    ap.add_argument("--rounds", type=int, default=1, help="streams: times each transport runs")
    ap.add_argument(
        "--nice", default="10", help="streams: the renderer's nice values, comma-separated"
    )
    ap.add_argument(
        "--facets", default="28x16,16x8", help="facets: SLICESxSTACKS variants to compare"
    )
    args = ap.parse_args()
    what = set(args.only.split(","))
    print(machine())
    if "render" in what:
        render([(320, 240), (640, 480), (1280, 720)])
    if "facets" in what:
        pairs = [f.split("x") for f in args.facets.split(",")]
        facets([(int(a), int(b)) for a, b in pairs])
    if "jpeg" in what:
        jpeg()
    if "idle" in what:
        idle(args.seconds)
    if "streams" in what:
        for _ in range(args.rounds):
            for transport in args.transports.split(","):
                for nice in args.nice.split(","):
                    streams(args.seconds, transport, int(nice))


if __name__ == "__main__":
    main()
