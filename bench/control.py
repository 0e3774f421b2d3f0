"""The controller core and the simulation: loop cost, real-time factor, IK, Ruckig,
stream latency.

    python bench/control.py [--seconds 10]

* loop cost per cycle (read, controller, write, physics, publishing) with both arms
  moving (a BothArms MoveLine back and forth), median and p99 (goal: median <= 250 us);
* headless real-time factor at ``speed=0`` over the same run (goal: >= 5x);
* IK per cycle: the two damped least-squares steps of a BothArms MoveLine cycle
  (goal: <= 100 us);
* Ruckig: one online update of the 20-joint tracker;
* stream latency: from publishing a StreamingCommand (a client in this process, over
  loopback Zenoh) to the control cycle whose torques first use it (goal: median <= 2 ms),
  at real-time pacing and 200 Hz.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
import pinocchio as pin

from backends.sim import SimBackend
from bench.common import machine
from gateway.client import connect
from gateway.robot import HOME
from gateway.server import Gateway
from schemas import JOINT_NAMES, MoveRobot_Goal

HOME_Q = np.array([HOME[n] for n in JOINT_NAMES])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def us(xs: list[float] | np.ndarray) -> str:
    a = np.asarray(xs) * 1e6
    return f"median {np.median(a):.1f} us, p99 {np.percentile(a, 99):.1f} us"


def loop_cost(seconds: float) -> None:
    """The gateway's own loop (publishing included) with no client attached, idle and
    with both arms going back and forth along lines; motions go straight to the
    controller, as the action server hands them over, so that no client shares this
    process's GIL with the loop."""
    port = free_port()
    b = SimBackend(speed=0)
    gw = Gateway(b, listen=[f"tcp/127.0.0.1:{port}"])
    try:
        time.sleep(1.0)
        wall0, sim0 = time.perf_counter(), b.robot.time
        time.sleep(seconds / 2)
        idle_rtf = (b.robot.time - sim0) / (time.perf_counter() - wall0)
        ctl = b.controller
        home = b.kin.ee_pose(b.robot.read()[1].copy())
        out = list(home)
        out[0] += 0.08
        out[7] += 0.08
        out[2] -= 0.06
        out[9] -= 0.06
        b.cycle_times = []
        b.control_times = []
        wall0, sim0 = time.perf_counter(), b.robot.time
        while time.perf_counter() - wall0 < seconds:
            for target in (out, home):
                m = ctl.submit(
                    MoveRobot_Goal(type="MoveLine", motion_group="BothArms", target=target)
                )
                m.done.wait(60)
                assert m.success, m.message
        rtf = (b.robot.time - sim0) / (time.perf_counter() - wall0)
        ct, cc = b.cycle_times, b.control_times
        b.cycle_times = b.control_times = None
        print(
            f"- control loop per cycle (read, controller, write), both arms in MoveLine: {us(cc)}"
        )
        print(
            f"- whole simulator cycle (the above, hands and base servos, physics step, "
            f"publications), both arms in MoveLine: {us(ct)} over {len(ct)} cycles"
        )
        print(
            f"- headless real-time factor (speed=0, no cameras): idle {idle_rtf:.1f}x, "
            f"both arms in MoveLine {rtf:.1f}x"
        )
    finally:
        gw.close()


def ik_and_ruckig() -> None:
    b = SimBackend(speed=0)
    kin, ctl = b.kin, b.controller
    q = HOME_Q.copy()
    kin.forward(q)
    targets = {s: kin.tool_se3(s).copy() for s in ("left", "right")}
    for s in targets:
        targets[s] = pin.SE3(targets[s].rotation, targets[s].translation + np.array([0.05, 0, 0]))
    times = []
    for _ in range(2000):
        t = time.perf_counter()
        for s in ("left", "right"):
            kin.ik_step(q, s, targets[s])
        times.append(time.perf_counter() - t)
    print(f"- IK per cycle, both arms (two DLS steps): {us(times)}")
    otg, inp, out = ctl.tracker.otg, ctl.tracker.inp, ctl.tracker.out
    inp.target_position = (HOME_Q + 0.3).tolist()
    times = []
    for _ in range(2000):
        inp.target_position = (np.asarray(inp.target_position) + 1e-4).tolist()
        t = time.perf_counter()
        otg.update(inp, out)
        out.pass_to_input(inp)
        times.append(time.perf_counter() - t)
    print(f"- Ruckig online update, 20 joints, moving target: {us(times)}")


def stream_latency(frames: int = 1000, rate: float = 200.0) -> None:
    port = free_port()
    b = SimBackend(speed=1.0)
    gw = Gateway(b, listen=[f"tcp/127.0.0.1:{port}"])
    try:
        with connect(f"tcp/127.0.0.1:{port}") as r:
            res = r.action(
                "/control/move_robot",
                {"type": "StartJointStreaming", "motion_group": "Primary"},
                timeout=30,
            )
            rid = res.result.request_id
            base = HOME_Q[6:13]
            b.controller.frame_applied = applied = []
            sent = []
            pub = r.node.publisher("/control/streaming_command_sim", "command")
            t0 = time.perf_counter()
            for k in range(frames):
                while time.perf_counter() < t0 + k / rate:
                    time.sleep(0.0002)
                x = base.copy()
                x[0] += 0.1 * np.sin(k / rate)
                msg = {"request_id": rid, "streaming_finished": False, "position": x.tolist()}
                sent.append(time.perf_counter())
                pub.put(msg)
            time.sleep(0.2)
            b.controller.frame_applied = None
        n = min(len(sent), len(applied))
        lat = np.array(applied[:n]) - np.array(sent[:n])
        print(
            f"- stream latency, publish to the cycle that uses it ({n} frames at "
            f"{rate:g} Hz): {us(lat)}"
        )
    finally:
        gw.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    print(f"# control: {machine()}, pinocchio {pin.__version__}")
    loop_cost(a.seconds)
    ik_and_ruckig()
    stream_latency()


if __name__ == "__main__":
    main()
