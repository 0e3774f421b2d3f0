"""The simulated world: lidar scan cost, and the real-time factor with everything on.

    python bench/world.py [--seconds 8]

* one lidar scan (541 rays over 270 degrees, mj_multiRay against the world), median;
* the headless real-time factor at ``speed=0`` of the whole gateway loop with the swerve
  base driving in circles, both hands fitted and servoed, the IMU at 100 Hz and both
  lidars at 10 Hz (goal: >= 3x), and the loop's cost per cycle.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from backends.sim import SimBackend
from bench.common import machine
from gateway.server import Gateway


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=8.0)
    a = ap.parse_args()
    print(f"# world: {machine()}")
    b = SimBackend(speed=0)
    lidar = b.periphery.lidars["front"]
    times = []
    for _ in range(300):
        t = time.perf_counter()
        lidar.scan()
        times.append(time.perf_counter() - t)
    print(
        f"- one lidar scan (541 rays): median {np.median(times) * 1e6:.0f} us, "
        f"p99 {np.percentile(times, 99) * 1e6:.0f} us"
    )
    gw = Gateway(b, listen=[f"tcp/127.0.0.1:{free_port()}"])
    try:
        time.sleep(1.0)
        b.cycle_times = []
        base = b.periphery.base
        wall0, sim0 = time.perf_counter(), b.robot.time
        while time.perf_counter() - wall0 < a.seconds:
            base.command_twist(0.4, 0.3, b.robot.time)  # the watchdog sees a live client
            time.sleep(0.05)
        rtf = (b.robot.time - sim0) / (time.perf_counter() - wall0)
        ct = np.array(b.cycle_times) * 1e6
        b.cycle_times = None
        print(
            f"- real-time factor, base driving, two hands, IMU 100 Hz, two lidars 10 Hz: "
            f"{rtf:.1f}x; loop cost per cycle median {np.median(ct):.0f} us, "
            f"p99 {np.percentile(ct, 99):.0f} us"
        )
    finally:
        gw.close()


if __name__ == "__main__":
    main()
