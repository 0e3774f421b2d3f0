"""The rclpy bridge on the simulator's real feedback, against native rclpy, in one run.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=42 python bench/ros2_bridge.py [SECONDS]

``rgw sim --no-cameras`` and ``rgw ros2-bridge`` run as deployed, each in a process of
its own; so does a native rclpy publisher (the baseline, as a ROS driver of the robot
would be), publishing the same 20-joint JointState at 200 Hz on its own topic. This
process listens, with the middleware's own stamps (rclpy's ``MessageInfo``: the DDS
writer's ``source_timestamp`` and the reader's ``received_timestamp``, the system clock
of this one machine):

* native: ``received - source`` of ``/bench/joint_native``, the DDS hop alone;
* through the bridge: ``/feedback/joint_sim``, each message matched by its header stamp
  with the same message received over Zenoh by this process (a Zenoh subscriber beside
  the bridge's, on the same host): ``received - zenoh`` is what the bridge path costs
  from the moment the sample is on the Zenoh side, and ``source - zenoh`` the bridge's
  own added delay (decode, convert, publish) before DDS carries it.

The bridge's log is checked for errors and for a clean exit at the end.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState as RosJointState

import schemas as S
from bench.common import machine
from gateway.client import connect

ROOT = Path(__file__).resolve().parent.parent
RATE = 200.0
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: The listener keeps more than the publishers' depth, so that a stall of this (shared)
#: machine is not counted against either path as a drop.
LISTEN = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Stamps:
    """What one subscription saw: header stamp -> (source_timestamp, received_timestamp)
    in ns, from the middleware."""

    def __init__(self, node: Node, topic: str) -> None:
        self.by_stamp: dict[tuple[int, int], tuple[int, int]] = {}
        node.create_subscription(RosJointState, topic, self._on, LISTEN)

    def _on(self, msg: Any, info: Any) -> None:
        st = msg.header.stamp
        self.by_stamp[(st.sec, st.nanosec)] = (info["source_timestamp"], info["received_timestamp"])


def spin(executor: SingleThreadedExecutor, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            return


def native_publisher(t0: float, seconds: float) -> None:
    """The baseline, in a process of its own: JointState at RATE from wall time ``t0``
    (time.time) for ``seconds``; each message's stamp is its sequence number."""
    rclpy.init()
    node = Node("bench_native")
    pub = node.create_publisher(RosJointState, "/bench/joint_native", RELIABLE)
    names = list(S.JOINT_NAMES)
    for k in range(int(seconds * RATE)):
        m = RosJointState(name=names, position=[0.1] * 20, velocity=[0.0] * 20, effort=[0.0] * 20)
        m.header.stamp.sec, m.header.stamp.nanosec = k, 0
        time.sleep(max(0.0, t0 + (k + 0.5) / RATE - time.time()))
        pub.publish(m)
    time.sleep(0.5)
    node.destroy_node()
    rclpy.shutdown()


def start(args: list[str], log_path: Path) -> tuple[subprocess.Popen[bytes], Any]:
    log = log_path.open("w")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli.main", *args], cwd=ROOT, env=env, stdout=log,
        stderr=subprocess.STDOUT,
    )  # fmt: skip
    return proc, log


def stop(proc: subprocess.Popen[bytes], log: Any) -> int:
    """End a process this script started, by its pid; its exit status."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    log.close()
    return proc.returncode


def pct(a: np.ndarray) -> str:
    p90, p99 = np.percentile(a, 90), np.percentile(a, 99)
    return f"median {np.median(a):.0f} us, p90 {p90:.0f}, p99 {p99:.0f}"


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"rgw-bench-bridge-{os.getpid()}"
    tmp.mkdir(parents=True, exist_ok=True)
    port = free_port()
    where = f"tcp/127.0.0.1:{port}"
    sim, sim_log = start(
        ["sim", "--no-cameras", "--listen", where, "--state-dir", str(tmp / "state")],
        tmp / "sim.log",
    )
    bridge = bridge_log = None
    rclpy.init()
    sub_node = Node("bench_listener")
    ex = SingleThreadedExecutor()
    ex.add_node(sub_node)
    halt = threading.Event()
    spinner = threading.Thread(target=spin, args=(ex, halt), daemon=True)
    native_proc = None
    zenoh: dict[tuple[int, int], int] = {}
    try:
        with connect([where], timeout=120, wait=120) as robot:
            bridge, bridge_log = start(["ros2-bridge", "--connect", where], tmp / "bridge.log")
            deadline = time.monotonic() + 120
            while "endpoints bridged" not in (tmp / "bridge.log").read_text():
                assert bridge.poll() is None and time.monotonic() < deadline, (
                    tmp / "bridge.log"
                ).read_text()
                time.sleep(0.05)
            via_bridge = Stamps(sub_node, "/feedback/joint_sim")
            native = Stamps(sub_node, "/bench/joint_native")
            spinner.start()

            def on_zenoh(msg: Any) -> None:
                zenoh[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.time_ns()

            t0 = time.time() + 4.0  # discovery, and the bridge's Zenoh subscription on demand
            native_proc = subprocess.Popen(
                [sys.executable, __file__, "--native", str(t0), str(seconds)], cwd=ROOT
            )
            time.sleep(max(0.0, t0 - time.time()))
            with robot.subscribe("/feedback/joint", on_zenoh, keep=1):
                time.sleep(seconds)
            native_proc.wait(timeout=60)
            time.sleep(0.5)
        load = os.getloadavg()
        print(
            f"# ros2 bridge on rgw sim's /feedback/joint_sim ({RATE:g} Hz), {seconds:g} s: "
            f"{machine()}, load average {load[0]:.1f}, RMW "
            f"{os.environ.get('RMW_IMPLEMENTATION', 'default')}"
        )
        nat = np.array([(r - s) / 1e3 for s, r in native.by_stamp.values()])
        both = [(zenoh[k], *via_bridge.by_stamp[k]) for k in zenoh if k in via_bridge.by_stamp]
        z = np.array(both, dtype=float)
        hop = (z[:, 2] - z[:, 1]) / 1e3  # the bridge's DDS hop: received - source
        path = (z[:, 2] - z[:, 0]) / 1e3  # zenoh -> ROS subscriber, through the bridge
        added = (z[:, 1] - z[:, 0]) / 1e3  # zenoh -> the bridge's DDS write
        expected = int(seconds * RATE)
        print(f"- native rclpy (another process), DDS hop: {pct(nat)} ({len(nat)}/{expected})")
        print(
            f"- through the bridge, Zenoh sample -> ROS callback: {pct(path)} "
            f"({len(both)} matched of {len(zenoh)} on Zenoh)"
        )
        print(f"  of which the bridge's DDS hop (received - source): {pct(hop)}")
        print(f"  the bridge's own added delay (Zenoh sample -> DDS write): {pct(added)}")
        print(f"  ratio of medians, bridge path / native: {np.median(path) / np.median(nat):.2f}")
    finally:
        halt.set()
        if native_proc is not None and native_proc.poll() is None:
            native_proc.kill()
            native_proc.wait()
        if bridge is not None:
            code = stop(bridge, bridge_log)
            text = (tmp / "bridge.log").read_text()
            problems = [
                line
                for line in text.splitlines()
                if "terminate called" in line or "Traceback" in line or "ERROR" in line
            ]
            print(f"- bridge exit status {code}; {len(problems)} problem lines in its log")
            for line in problems:
                print(f"  {line}")
        stop(sim, sim_log)
        if spinner.is_alive():
            spinner.join(timeout=2)
        ex.shutdown()
        sub_node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    if sys.argv[1:2] == ["--native"]:
        native_publisher(float(sys.argv[2]), float(sys.argv[3]))
    else:
        main()
