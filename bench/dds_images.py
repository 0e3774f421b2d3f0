"""640x480 rgb8 images between two bare rclpy processes, with and without the robot
side's Fast DDS profile (examples/ros2/fastdds_short_lease.xml): what the middleware
alone delivers, the gateway out of the path.

    python bench/dds_images.py [--frames 150] [--domain 79]

Each case starts a subscriber process, then a publisher process that sends ``--frames``
``sensor_msgs/Image`` (921,600 bytes of pixels) at 15 Hz once the subscriber is matched;
the subscriber prints how many it received. Cases: sensor data QoS (best effort, depth
5) with Fast DDS's defaults, the same with the profile, and reliable (depth 10) with the
defaults.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

ROOT = Path(__file__).resolve().parent.parent
PROFILE = ROOT / "examples" / "ros2" / "fastdds_short_lease.xml"
RATE_HZ = 15.0


def _qos(kind: str) -> QoSProfile:
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    if kind == "best_effort":
        return qos_profile_sensor_data
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def publish(frames: int, qos: str) -> None:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import Image

    rclpy.init()
    node = Node("bench_dds_images_pub")
    pub = node.create_publisher(Image, "/bench/image", _qos(qos))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # the match is seen by both sides
    msg = Image(height=480, width=640, encoding="rgb8", step=1920, data=bytes(921_600))
    t0 = time.monotonic()
    for i in range(frames):
        msg.header.frame_id = str(i)
        pub.publish(msg)
        time.sleep(max(0.0, t0 + (i + 1) / RATE_HZ - time.monotonic()))
    time.sleep(1.0)
    node.destroy_node()
    rclpy.shutdown()


def subscribe(frames: int, qos: str) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import Image

    rclpy.init()
    node = Node("bench_dds_images_sub")
    got: list[int] = []
    node.create_subscription(
        Image,
        "/bench/image",
        lambda m: got.append(int(m.header.frame_id)),
        _qos(qos),
    )
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + frames / RATE_HZ + 40
    while time.monotonic() < deadline and not (got and got[-1] >= frames - 1):
        executor.spin_once(timeout_sec=0.1)
    print(f"received {len(got)}/{frames}", flush=True)
    node.destroy_node()
    rclpy.shutdown()


def case(frames: int, qos: str, profile: bool, domain: int) -> str:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
    if profile:
        env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(PROFILE)
    me = [sys.executable, __file__]
    args = ["--frames", str(frames), "--qos", qos]
    sub = subprocess.Popen(
        [*me, "--role", "sub", *args], env=env, stdout=subprocess.PIPE, text=True
    )
    time.sleep(2.0)  # the subscriber is up first, as a viewer would be
    pub = subprocess.run([*me, "--role", "pub", *args], env=env, check=False)
    out, _ = sub.communicate(timeout=120)
    return out.strip() + ("" if pub.returncode == 0 else f" (publisher exit {pub.returncode})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--domain", type=int, default=79)
    ap.add_argument("--role", choices=("pub", "sub"))
    ap.add_argument("--qos", choices=("best_effort", "reliable"), default="best_effort")
    a = ap.parse_args()
    if a.role == "pub":
        publish(a.frames, a.qos)
        return
    if a.role == "sub":
        subscribe(a.frames, a.qos)
        return
    load = os.getloadavg()[0]
    print(f"# 640x480 rgb8 at {RATE_HZ:g} Hz between two rclpy processes, load {load:.1f}")
    for qos, profile in (("best_effort", False), ("best_effort", True), ("reliable", False)):
        where = "with examples/ros2/fastdds_short_lease.xml" if profile else "Fast DDS defaults"
        print(f"- {qos}, {where}: {case(a.frames, qos, profile, a.domain)}", flush=True)


if __name__ == "__main__":
    main()
