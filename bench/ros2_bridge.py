"""The rclpy bridge against native rclpy, in the same run.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=42 python bench/ros2_bridge.py

* latency of ``/feedback/joint_sim`` (JointState, 20 joints) from publication to a ROS 2
  subscriber's callback: through the gateway and the bridge (Zenoh publication, bridge,
  DDS) against a native rclpy publisher on the same DDS, at 200 Hz;
* image throughput: 640x480 rgb8 frames back to back, through the bridge and native.

Everything runs in this process (gateway with no robot, bridge, ROS nodes) so one clock
stamps both ends; the stamp travels in ``header.stamp``.
"""

from __future__ import annotations

import os
import socket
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
from gateway.ros2.bridge import Bridge
from gateway.server import Gateway

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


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


def main() -> None:
    n, rate = 2000, 200.0
    rclpy.init()
    port = free_port()
    gw = Gateway(NullBackend(), listen=[f"tcp/127.0.0.1:{port}"], names="sim")
    # the null backend publishes nothing: this benchmark publishes for it
    joint_pub = gw.node.publisher("/feedback/joint_sim", "state")
    image_pub = gw.node.publisher("/camera/left_eye", "image")
    bridge = Bridge([f"tcp/127.0.0.1:{port}"], node_name="bench_bridge")
    bridge_thread = bridge.start()
    sub_node, pub_node = Node("bench_listener"), Node("bench_native")
    ex = SingleThreadedExecutor()
    ex.add_node(sub_node)
    stop = threading.Event()
    threading.Thread(target=spin, args=(ex, stop), daemon=True).start()
    via_bridge = Listener(sub_node, RosJointState, "/feedback/joint_sim", RELIABLE)
    native = Listener(sub_node, RosJointState, "/bench/joint_native", RELIABLE)
    native_pub = pub_node.create_publisher(RosJointState, "/bench/joint_native", RELIABLE)
    names = list(S.JOINT_NAMES)
    try:
        time.sleep(2.0)  # discovery
        t0 = time.perf_counter()
        for k in range(n):
            time.sleep(max(0.0, t0 + k / rate - time.perf_counter()))
            joint_pub.put(
                S.JointState(
                    header=S.Header(stamp=stamp_now()),
                    name=names,
                    position=[0.1] * 20,
                    velocity=[0.0] * 20,
                    effort=[0.0] * 20,
                )
            )
            m = RosJointState(
                name=names, position=[0.1] * 20, velocity=[0.0] * 20, effort=[0.0] * 20
            )
            st = stamp_now()
            m.header.stamp.sec, m.header.stamp.nanosec = st.sec, st.nanosec
            native_pub.publish(m)
        time.sleep(0.5)
        print(f"# ros2 bridge: {machine()}, RMW {os.environ.get('RMW_IMPLEMENTATION', 'default')}")
        for label, lst in (
            ("through the gateway's Zenoh and the bridge", via_bridge),
            ("native rclpy publisher", native),
        ):
            a = np.array(lst.lat[100:]) * 1e6
            print(
                f"- /feedback/joint latency, {label}: median {np.median(a):.0f} us, "
                f"p99 {np.percentile(a, 99):.0f} us ({lst.count}/{n} received)"
            )
        ratio = np.median(via_bridge.lat[100:]) / np.median(native.lat[100:])
        print(f"  ratio of medians: {ratio:.2f}")

        frames = 200
        img_bridge = Listener(sub_node, RosImage, "/camera/left_eye", qos_profile_sensor_data)
        img_native = Listener(sub_node, RosImage, "/bench/image_native", qos_profile_sensor_data)
        img_pub = pub_node.create_publisher(
            RosImage, "/bench/image_native", qos_profile_sensor_data
        )
        time.sleep(2.0)
        data = bytes(640 * 480 * 3)
        for label, send, lst in (
            (
                "through the bridge",
                lambda: image_pub.put(
                    S.Image(
                        header=S.Header(stamp=stamp_now()),
                        height=480,
                        width=640,
                        encoding="rgb8",
                        step=1920,
                        data=data,
                    )
                ),
                img_bridge,
            ),
            ("native rclpy", lambda: img_pub.publish(_ros_image(data)), img_native),
        ):
            t = time.perf_counter()
            for _ in range(frames):
                send()
                time.sleep(1 / 60)  # a camera's pace: 60 Hz offered
            time.sleep(0.5)
            wall = time.perf_counter() - t - 0.5
            print(
                f"- 640x480 rgb8 at 60 Hz offered, {label}: {lst.count / wall:.1f} frames/s "
                f"received ({lst.count}/{frames}), median age "
                f"{np.median(lst.lat) * 1e3:.1f} ms"
            )
    finally:
        stop.set()
        bridge.close()
        bridge_thread.join(timeout=2)
        gw.close()
        rclpy.shutdown()


def _ros_image(data: bytes) -> RosImage:
    m = RosImage(height=480, width=640, encoding="rgb8", step=1920)
    m.data = data
    st = stamp_now()
    m.header.stamp.sec, m.header.stamp.nanosec = st.sec, st.nanosec
    return m


if __name__ == "__main__":
    main()
