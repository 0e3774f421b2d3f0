"""The gateway in front of a ROS 2 robot (``rgw serve --backend ros2``) against the
robot's own Zenoh, in one run, on the stand-in robot.

    python bench/ros2_backend.py [--seconds 20] [--calls 100]

The stand-in is ``rgw sim --names plain`` with ``rgw ros2-bridge`` on a ROS domain of
this run's own; the front gateway runs on the same domain, on another Zenoh port. This
process is a Zenoh client of both at once and receives each message twice: once from
the stand-in's own Zenoh, once through the hop (bridge, DDS, the front gateway's rclpy
node, its Zenoh). Both copies carry the same ``header.stamp`` (the simulator's), so the
difference of their arrival times on this process's one clock is what the hop adds,
message by message, with no clock shared across processes needed:

* ``/feedback/joint`` (JointState, 20 joints, 200 Hz): added latency (median, p90, p99)
  and how many of the stand-in's messages came through;
* ``/camera/left_eye`` (640x480 rgb8 at 15 Hz): the rate through the hop and its added
  latency;
* a service round trip, ``/map_manager/get_map_name``, direct and through the hop;
* the first message of a topic nobody read (the IMU, both lidars, odometry, the chassis
  pose, one after the other): seconds from a client's subscription to its first
  message, direct and through the hop (the front gateway takes a topic from ROS only
  while something reads it, so the hop's includes a new DDS match).

``--split`` also puts an rclpy node in this process, on the stand-in's ROS domain, to
say where the hop's time goes: a subscriber of ``/feedback/joint`` (reliable, depth 100)
gives each message's arrival on ROS, so ``sim Zenoh -> ROS here`` is the bridge and DDS,
``ROS here -> hop`` the front gateway and its Zenoh; an rclpy client calls the bridge's
``get_map_name`` directly (the bridge and DDS without the front gateway).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import msgspec
import numpy as np

from bench.common import machine
from gateway.client import connect
from tests.standin import StandIn, ros_env


class Arrivals:
    """Arrival times by stamp, for one topic on one gateway."""

    def __init__(self) -> None:
        self.at: dict[tuple[int, int], float] = {}
        self.lock = threading.Lock()

    def on(self, sample: object) -> None:
        t = time.perf_counter()
        body = sample.payload.to_bytes()  # type: ignore[attr-defined]
        st = msgspec.msgpack.decode(body)["header"]["stamp"]
        with self.lock:
            self.at[(st["sec"], st["nanosec"])] = t


def added(direct: Arrivals, hop: Arrivals) -> tuple[np.ndarray, int, int]:
    with direct.lock, hop.lock:
        both = [k for k in direct.at if k in hop.at]
        d = np.array([hop.at[k] - direct.at[k] for k in both]) * 1e3
        return d, len(direct.at), len(both)


def pct(a: np.ndarray) -> str:
    if not len(a):
        return "no samples"
    p50, p90, p99 = np.percentile(a, [50, 90, 99])
    return f"median {p50:.2f} ms, p90 {p90:.2f} ms, p99 {p99:.2f} ms"


def watch(
    sim: object, front: object, key: str, seconds: float, probe: RosProbe | None = None
) -> tuple[Arrivals, Arrivals]:
    direct, hop = Arrivals(), Arrivals()
    subs = [
        sim.node.session.declare_subscriber(key, direct.on),  # type: ignore[attr-defined]
        front.node.session.declare_subscriber(key, hop.on),  # type: ignore[attr-defined]
    ]
    time.sleep(2.0)  # both flowing (a camera starts rendering when watched)
    with direct.lock, hop.lock:
        direct.at.clear()
        hop.at.clear()
    if probe is not None:
        probe.record(True)
    time.sleep(seconds)
    # the window is the direct copies': the hop's copies of its last messages are still
    # on their way when it closes (undeclared at once, they were counted as lost)
    subs[0].undeclare()
    time.sleep(0.5)
    subs[1].undeclare()
    if probe is not None:
        probe.record(False)
    return direct, hop


class RosProbe:
    """An rclpy node in this process on the stand-in's graph (``--split``)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from gateway.ros2.convert import ros_class
        from schemas import BY_NAME

        self.rclpy = rclpy
        rclpy.init()
        self.node = Node("bench_ros2_backend_probe")
        self.joints = Arrivals()
        self.joints.at.clear()
        self._recording = False
        joint_cls = ros_class(BY_NAME["/feedback/joint"].type)
        self.srv_cls = ros_class(BY_NAME["/map_manager/get_map_name"].type)
        self.node.create_subscription(
            joint_cls,
            "/feedback/joint",
            self._on_joint,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
        )
        self.client: Any = self.node.create_client(self.srv_cls, "/map_manager/get_map_name")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def _on_joint(self, msg: object) -> None:
        t = time.perf_counter()
        st = msg.header.stamp  # type: ignore[attr-defined]
        if self._recording:
            with self.joints.lock:
                self.joints.at[(st.sec, st.nanosec)] = t

    def record(self, on: bool) -> None:
        with self.joints.lock:
            if on:
                self.joints.at.clear()
            self._recording = on

    def round_trips(self, n: int) -> np.ndarray:
        if not self.client.wait_for_service(timeout_sec=10):
            return np.array([])
        out = []
        for _ in range(n):
            done = threading.Event()
            t0 = time.perf_counter()
            future = self.client.call_async(self.srv_cls.Request())
            future.add_done_callback(lambda _f, done=done: done.set())
            done.wait(10)
            out.append((time.perf_counter() - t0) * 1e3)
        return np.array(out)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown()


#: Topics no one reads during the run before their first message is timed.
FIRSTS = (
    "imu/chassis/refined",
    "laser_scan/front",
    "laser_scan/rear",
    "feedback/odom",
    "feedback/chassis_pose",
)


def first_message(robot: object, key: str, timeout: float = 30.0) -> float:
    """Milliseconds from declaring a subscriber of ``key`` to its first sample."""
    came = threading.Event()
    t0 = time.perf_counter()
    sub = robot.node.session.declare_subscriber(key, lambda _s: came.set())  # type: ignore[attr-defined]
    try:
        if not came.wait(timeout):
            return float("nan")
        return (time.perf_counter() - t0) * 1e3
    finally:
        sub.undeclare()


def round_trips(robot: object, n: int) -> np.ndarray:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        robot.call("/map_manager/get_map_name")  # type: ignore[attr-defined]
        out.append((time.perf_counter() - t0) * 1e3)
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--calls", type=int, default=100)
    ap.add_argument("--domain", type=int, default=60 + os.getpid() % 10)
    ap.add_argument("--split", action="store_true", help="where the hop's time goes")
    a = ap.parse_args()
    probe: RosProbe | None = None
    rt_ros = np.array([])
    with tempfile.TemporaryDirectory() as folder:
        st = StandIn(Path(folder), a.domain)
        try:
            st.start()
            if a.split:  # this process on the stand-in's graph, as its children are
                os.environ.update(
                    {k: v for k, v in ros_env(a.domain).items() if k.startswith(("ROS_", "FAST"))}
                )
                probe = RosProbe()
            with connect(st.sim.locator) as sim, connect(st.front_locator, wait=60) as front:
                front.next("/feedback/joint", timeout=60)
                load0 = os.getloadavg()
                jd, jh = watch(sim, front, "feedback/joint", a.seconds, probe)
                cd, ch = watch(sim, front, "camera/left_eye", a.seconds)
                rt_direct = round_trips(sim, a.calls)
                rt_hop = round_trips(front, a.calls)
                first_direct = np.array([first_message(sim, k) for k in FIRSTS])
                first_hop = np.array([first_message(front, k) for k in FIRSTS])
                if probe is not None:
                    rt_ros = probe.round_trips(a.calls)
                load1 = os.getloadavg()
        finally:
            if probe is not None:
                probe.close()
            logs = st.stop()
    j_lat, j_n, j_both = added(jd, jh)
    c_lat, c_n, c_both = added(cd, ch)
    print(f"# ros2 backend: {machine()}, load average {load0[0]:.1f} -> {load1[0]:.1f}")
    print(
        f"- /feedback/joint through the hop: {j_both / a.seconds:.1f} Hz "
        f"(direct {j_n / a.seconds:.1f} Hz), {j_both}/{j_n} of the direct messages came "
        f"through; added latency {pct(j_lat)}"
    )
    print(
        f"- /camera/left_eye 640x480 through the hop: {c_both / a.seconds:.1f} Hz "
        f"(direct {c_n / a.seconds:.1f} Hz), {c_both}/{c_n} came through; added latency "
        f"{pct(c_lat)}"
    )
    print(
        f"- /map_manager/get_map_name round trip ({a.calls} calls): direct "
        f"{pct(rt_direct)}; through the hop {pct(rt_hop)}"
    )
    print(
        f"- first message of a topic nobody read ({len(FIRSTS)} topics): direct "
        f"median {np.median(first_direct):.0f} ms, max {np.max(first_direct):.0f} ms; "
        f"through the hop median {np.median(first_hop):.0f} ms, max {np.max(first_hop):.0f} ms"
    )
    if probe is not None:
        with jd.lock, jh.lock, probe.joints.lock:
            ros = probe.joints.at
            ks = [k for k in jd.at if k in ros]
            to_ros = np.array([ros[k] - jd.at[k] for k in ks]) * 1e3
            front_part = np.array([jh.at[k] - ros[k] for k in ks if k in jh.at]) * 1e3
        print(
            f"- /feedback/joint split: {len(ks)}/{j_n} reached ROS here; sim Zenoh -> ROS "
            f"here (the bridge, DDS) {pct(to_ros)}; ROS here -> through the hop (the front "
            f"gateway, its Zenoh) {pct(front_part)}"
        )
        print(
            f"- /map_manager/get_map_name split: rclpy here -> the bridge (no front "
            f"gateway) {pct(rt_ros)}"
        )
    for name in ("front", "bridge"):
        if "Traceback" in logs.get(name, ""):
            print(f"- {name} log has a traceback:\n{logs[name][-2000:]}")


if __name__ == "__main__":
    main()
