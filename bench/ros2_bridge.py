"""The rclpy bridge against native rclpy, in the same run.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=42 python bench/ros2_bridge.py

* latency of ``/feedback/joint_sim`` (JointState, 20 joints) from publication to a ROS 2
  subscriber's callback: through the gateway and the bridge (Zenoh publication, bridge,
  DDS) against a native rclpy publisher on the same DDS, at 200 Hz, interleaved (the
  native message half a period after the gateway's, so that neither waits on the other);
* the age of 640x480 rgb8 images at 60 Hz offered, through the bridge and native.

The gateway (no robot: this script publishes for it) and the ROS nodes run in this
process; the bridge runs as deployed, ``rgw ros2-bridge`` in a process of its own.
``time.perf_counter`` is CLOCK_MONOTONIC, one clock for every process, so the stamp in
``header.stamp`` gives the age at the subscriber. The bridge's log is checked for
errors and for a clean exit at the end.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Image as RosImage
from sensor_msgs.msg import JointState as RosJointState

import schemas as S
from backends import NullBackend
from bench.common import machine
from gateway.server import Gateway

ROOT = Path(__file__).resolve().parent.parent

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: The listener keeps more than the publishers' depth, so that a stall of this (shared)
#: machine is not counted against either path as a drop.
LISTEN = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stamp_now() -> S.Time:
    ns = time.perf_counter_ns()
    return S.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def age(msg: object) -> float:
    st = msg.header.stamp  # type: ignore[attr-defined]
    return time.perf_counter() - (st.sec + st.nanosec * 1e-9)


class Listener:
    def __init__(self, node: Node, cls: object, topic: str, qos: QoSProfile) -> None:
        self.lat: list[float] = []
        self.count = 0
        self.node = node
        node.create_subscription(cls, topic, self._on, qos)

    def _on(self, msg: object) -> None:
        self.lat.append(age(msg))
        self.count += 1


def spin(executor: SingleThreadedExecutor, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            return


def native_publisher(t0: float, n: int, rate: float, t1: float, frames: int) -> None:
    """The baseline, in a process of its own as a native ROS driver would be: JointState
    at ``t0 + (k + 0.5) / rate``, then images at ``t1 + (k + 0.5) / 60``."""
    rclpy.init()
    node = Node("bench_native")
    joints = node.create_publisher(RosJointState, "/bench/joint_native", RELIABLE)
    images = node.create_publisher(RosImage, "/bench/image_native", qos_profile_sensor_data)
    names = list(S.JOINT_NAMES)
    for k in range(n):
        m = RosJointState(name=names, position=[0.1] * 20, velocity=[0.0] * 20, effort=[0.0] * 20)
        time.sleep(max(0.0, t0 + (k + 0.5) / rate - time.perf_counter()))
        st = stamp_now()
        m.header.stamp.sec, m.header.stamp.nanosec = st.sec, st.nanosec
        joints.publish(m)
    data = bytes(640 * 480 * 3)
    for k in range(frames):
        time.sleep(max(0.0, t1 + (k + 0.5) / 60 - time.perf_counter()))
        images.publish(_ros_image(data))
    time.sleep(0.5)
    node.destroy_node()
    rclpy.shutdown()


def main() -> None:
    n, rate, frames = 2000, 200.0, 200
    rclpy.init()
    port = free_port()
    gw = Gateway(NullBackend(), listen=[f"tcp/127.0.0.1:{port}"], names="sim")
    # the null backend publishes nothing: this benchmark publishes for it
    joint_pub = gw.node.publisher("/feedback/joint_sim", "state")
    image_pub = gw.node.publisher("/camera/left_eye", "image")
    log_path = Path(os.environ.get("TMPDIR", "/tmp")) / f"rgw-bench-bridge-{os.getpid()}.log"
    log = log_path.open("w")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    bridge = subprocess.Popen(
        [sys.executable, "-m", "cli.main", "ros2-bridge", "--connect", f"tcp/127.0.0.1:{port}"],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    deadline = time.monotonic() + 60
    while "endpoints bridged" not in log_path.read_text():
        assert bridge.poll() is None and time.monotonic() < deadline, log_path.read_text()
        time.sleep(0.05)
    sub_node = Node("bench_listener")
    ex = SingleThreadedExecutor()
    ex.add_node(sub_node)
    stop = threading.Event()
    spinner = threading.Thread(target=spin, args=(ex, stop), daemon=True)
    spinner.start()
    via_bridge = Listener(sub_node, RosJointState, "/feedback/joint_sim", LISTEN)
    native = Listener(sub_node, RosJointState, "/bench/joint_native", LISTEN)
    img_bridge = Listener(sub_node, RosImage, "/camera/left_eye", qos_profile_sensor_data)
    img_native = Listener(sub_node, RosImage, "/bench/image_native", qos_profile_sensor_data)
    t0 = time.perf_counter() + 4.0  # discovery, and the bridge's Zenoh subscriptions on demand
    t1 = t0 + n / rate + 1.0
    native_proc = subprocess.Popen(
        [sys.executable, __file__, "--native", *map(str, (t0, n, rate, t1, frames))],
        cwd=ROOT,
        env=env,
    )
    names = list(S.JOINT_NAMES)
    try:
        for k in range(n):
            msg = S.JointState(
                name=names, position=[0.1] * 20, velocity=[0.0] * 20, effort=[0.0] * 20
            )
            time.sleep(max(0.0, t0 + k / rate - time.perf_counter()))
            msg.header.stamp = stamp_now()
            joint_pub.put(msg)
        data = bytes(640 * 480 * 3)
        for k in range(frames):
            img = S.Image(height=480, width=640, encoding="rgb8", step=1920, data=data)
            time.sleep(max(0.0, t1 + k / 60 - time.perf_counter()))
            img.header.stamp = stamp_now()
            image_pub.put(img)
        native_proc.wait(timeout=60)
        time.sleep(0.5)
        print(f"# ros2 bridge: {machine()}, RMW {os.environ.get('RMW_IMPLEMENTATION', 'default')}")
        for label, lst in (
            ("through the gateway's Zenoh and the bridge", via_bridge),
            ("native rclpy publisher (another process)", native),
        ):
            a = np.array(lst.lat[100:]) * 1e6
            print(
                f"- /feedback/joint latency, {label}: median {np.median(a):.0f} us, "
                f"p99 {np.percentile(a, 99):.0f} us ({lst.count}/{n} received)"
            )
        ratio = np.median(via_bridge.lat[100:]) / np.median(native.lat[100:])
        print(f"  ratio of medians: {ratio:.2f}")
        ages = []
        for label, lst in (("through the bridge", img_bridge), ("native rclpy", img_native)):
            ages.append(np.median(lst.lat) * 1e3)
            print(
                f"- 640x480 rgb8 at 60 Hz offered, {label}: {lst.count}/{frames} received, "
                f"median age {ages[-1]:.1f} ms"
            )
        print(f"  ratio of medians: {ages[0] / ages[1]:.2f}")
    finally:
        stop.set()
        if native_proc.poll() is None:
            native_proc.kill()
            native_proc.wait()
        bridge.terminate()
        code = bridge.wait(timeout=20)
        log.close()
        text = log_path.read_text()
        problems = [
            line
            for line in text.splitlines()
            if "terminate called" in line or "Traceback" in line or "ERROR" in line
        ]
        print(f"- bridge exit status {code}; {len(problems)} problem lines in its log")
        for line in problems:
            print(f"  {line}")
        spinner.join(timeout=2)
        ex.shutdown()
        sub_node.destroy_node()
        gw.close()
        rclpy.shutdown()


def _ros_image(data: bytes) -> RosImage:
    m = RosImage(height=480, width=640, encoding="rgb8", step=1920)
    m.data = data
    st = stamp_now()
    m.header.stamp.sec, m.header.stamp.nanosec = st.sec, st.nanosec
    return m


if __name__ == "__main__":
    if sys.argv[1:2] == ["--native"]:
        a = sys.argv[2:]
        native_publisher(float(a[0]), int(a[1]), float(a[2]), float(a[3]), int(a[4]))
    else:
        main()
