"""A 640x480 rgb8 frame across processes: Zenoh (TCP loopback), Zenoh shared memory,
rclpy (Fast DDS), in one run.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python bench/image_transport.py [--frames 150]
        [--modes zenoh-tcp,zenoh,zenoh-shm,rclpy,rclpy-best-effort] [--hop]

Zenoh modes: ``zenoh-tcp`` with shared memory off on both sessions (what a subscriber on
another host gets), ``zenoh`` with Zenoh's defaults (shared memory on: Zenoh copies a
large payload into its own transport pool), ``zenoh-shm`` with the payload written into
the publisher's own ``ShmProvider`` pool, as the cameras' renderer does. ``--hop`` puts a
third session between them, a peer that both connect to as clients: the renderer's
path (renderer, gateway, client).

Each mode runs a publisher process and a subscriber process; the publisher sends
``--frames`` frames at ``--rate`` Hz (after a warm-up) with its wall-clock send time
(Zenoh: the sample's attachment; rclpy: ``header.stamp``), the subscriber decodes each
frame into its message type (sensor_msgs/Image: msgspec for Zenoh, rclpy's own for ROS)
and records arrival minus send time. Modes alternate twice so that both see the same
machine load.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(50 + os.getpid() % 50))

_COMMON = r"""
import json, struct, sys, time
sys.path.insert(0, sys.argv[1])
W, H = 640, 480
mode, role, where = sys.argv[2], sys.argv[3], sys.argv[4]
frames, rate, hop = int(sys.argv[5]), float(sys.argv[6]), sys.argv[7] == "hop"
"""

_ZENOH = (
    _COMMON
    + r"""
import zenoh
from gateway.transport.codec import CODEC
from schemas import Header, Image
conf = zenoh.Config()
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("scouting/gossip/enabled", "false")
shm = mode == "zenoh-shm"
if mode == "zenoh-tcp":
    conf.insert_json5("transport/shared_memory/enabled", "false")
if role == "mid" or (role == "pub" and not hop):
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([where]))
else:
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([where]))
for _ in range(200):  # the client's session fails at once while the peer is not up yet
    try:
        s = zenoh.open(conf)
        break
    except zenoh.ZError:
        time.sleep(0.05)
with s:
    if role == "mid":
        print("ready", flush=True)
        sys.stdin.readline()
    elif role == "sub":
        lat = []
        def cb(smp):
            now = time.time_ns()
            img = CODEC.decode(smp.payload.to_bytes(), Image, "msgpack")
            assert len(img.data) == W * H * 3
            lat.append(now - struct.unpack("<q", smp.attachment.to_bytes())[0])
        sub = s.declare_subscriber("camera/left_eye", cb)
        print("ready", flush=True)
        sys.stdin.readline()
        time.sleep(0.2)
        print(json.dumps(lat), flush=True)
    else:
        drop = zenoh.CongestionControl.DROP
        pub = s.declare_publisher("camera/left_eye", congestion_control=drop)
        provider = None
        if shm:
            from zenoh.shm import BlockOn, GarbageCollect, ShmProvider
            provider = ShmProvider.default_backend(64 * 1024 * 1024)
        msg = Image(header=Header(frame_id="left_eye"), height=H, width=W, encoding="rgb8",
                    step=3 * W, data=bytes(range(256)) * (W * H * 3 // 256))
        while not pub.matching_status.matching:
            time.sleep(0.01)
        period = 1.0 / rate
        for k in range(frames + 20):
            t0 = time.perf_counter()
            wire = CODEC.encode(msg, "msgpack")
            att = struct.pack("<q", time.time_ns())
            if provider is not None:
                buf = provider.alloc(len(wire), BlockOn(GarbageCollect()))
                buf[0:len(wire)] = wire
                pub.put(buf, attachment=att)
            else:
                pub.put(wire, attachment=att)
            time.sleep(max(0.0, period - (time.perf_counter() - t0)))
"""
)

_ROS = (
    _COMMON
    + r"""
import array, rclpy
from rclpy.qos import qos_profile_sensor_data
# best effort (sensor data) loses whole 900 KB frames over UDP when one fragment drops:
# reliable, depth 5, as Zenoh's TCP link is
QOS = qos_profile_sensor_data if mode == "rclpy-best-effort" else 5
from sensor_msgs.msg import Image
rclpy.init()
node = rclpy.create_node(f"bench_image_{role}")
if role == "sub":
    lat = []
    def cb(msg):
        now = time.time_ns()
        assert len(msg.data) == W * H * 3
        lat.append(now - (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec))
    node.create_subscription(Image, "/camera/left_eye", cb, QOS)
    import threading
    done = threading.Event()
    def spin():
        while not done.is_set():
            rclpy.spin_once(node, timeout_sec=0.05)
    th = threading.Thread(target=spin, daemon=True); th.start()
    print("ready", flush=True)
    sys.stdin.readline()
    time.sleep(0.2)
    done.set(); th.join()
    print(json.dumps(lat), flush=True)
else:
    pub = node.create_publisher(Image, "/camera/left_eye", QOS)
    msg = Image(height=H, width=W, encoding="rgb8", step=3 * W)
    msg.header.frame_id = "left_eye"
    msg.data = array.array("B", bytes(range(256)) * (W * H * 3 // 256))
    while pub.get_subscription_count() == 0:
        time.sleep(0.01)
    time.sleep(0.5)
    period = 1.0 / rate
    for k in range(frames + 20):
        t0 = time.perf_counter()
        ns = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        pub.publish(msg)
        time.sleep(max(0.0, period - (time.perf_counter() - t0)))
rclpy.shutdown()
"""
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run(mode: str, frames: int, rate: float, hop: bool = False) -> list[float]:
    code = _ROS if mode.startswith("rclpy") else _ZENOH
    where = f"tcp/127.0.0.1:{free_port()}"
    args = [str(ROOT), mode]
    tail = [where, str(frames), str(rate), "hop" if hop else "direct"]
    mid = None
    if hop and not mode.startswith("rclpy"):
        mid = subprocess.Popen(
            [sys.executable, "-c", code, *args, "mid", *tail],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert mid.stdout is not None and mid.stdout.readline().strip() == "ready"
    if not mode.startswith("rclpy"):  # the publisher (or the hop) listens
        pub = subprocess.Popen([sys.executable, "-c", code, *args, "pub", *tail])
        sub = subprocess.Popen(
            [sys.executable, "-c", code, *args, "sub", *tail],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
    else:
        sub = subprocess.Popen(
            [sys.executable, "-c", code, *args, "sub", *tail],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        pub = subprocess.Popen([sys.executable, "-c", code, *args, "pub", *tail])
    assert sub.stdout is not None and sub.stdin is not None
    try:
        assert sub.stdout.readline().strip() == "ready", f"{mode}: the subscriber failed"
        pub.wait(300)
        sub.stdin.write("done\n")
        sub.stdin.flush()
        lat = json.loads(sub.stdout.readline())
        sub.wait(30)
    finally:
        if mid is not None and mid.stdin is not None:
            mid.stdin.close()
            mid.wait(30)
        for p in (pub, sub):
            if p.poll() is None:
                p.kill()
                p.wait()
    return [x / 1e6 for x in lat[10:]]  # ms, warm-up dropped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--rate", type=float, default=15.0)
    ap.add_argument("--modes", default="zenoh-tcp,zenoh,zenoh-shm,rclpy,rclpy-best-effort")
    ap.add_argument("--hop", action="store_true", help="Zenoh through a peer in between")
    ap.add_argument("--rounds", type=int, default=2, help="times each mode runs, interleaved")
    args = ap.parse_args()
    import numpy as np

    modes = args.modes.split(",")
    results: dict[str, list[float]] = {m: [] for m in modes}
    for _ in range(args.rounds):
        for m in modes:
            results[m] += run(m, args.frames, args.rate, args.hop)
    via = ", Zenoh through a peer in between" if args.hop else ""
    print(
        f"# 640x480 rgb8 (921600 B) across processes at {args.rate:g} Hz, "
        f"{args.frames} x {args.rounds}{via}; load average {os.getloadavg()[0]:.1f}"
    )
    for m, lat in results.items():
        a = np.array(lat)
        if not len(a):
            print(f"{m:17s} received    0")
            continue
        print(
            f"{m:17s} received {len(a):4d}  latency median {np.median(a):6.2f} ms, "
            f"p95 {np.percentile(a, 95):6.2f} ms"
        )


if __name__ == "__main__":
    main()
