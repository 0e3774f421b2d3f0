"""The navigation stack: estimator cost and what it costs the 1 kHz loop.

    python bench/navigation.py [--seconds 20]

Runs of the sim at ``speed=0`` (as fast as it can), the base turning in place at 0.4
rad/s by ``/control/cmd_vel`` (so the filter and SLAM update on every scan): without the
navigation stack (the baseline, before and after), with localization on the reference
map ``room``, and with mapping. For each: the control loop proper per cycle (read,
controller, write, as bench/control.py measures it), median and p99 (goal: p99 < 1 ms),
and the headless real-time factor (goal: >= 2x with localization); with the stack, the
estimator's time per scan in its own process (particle filter or SLAM update), median
and p95.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from backends.sim import SimBackend
from bench.common import machine
from gateway.client import connect
from gateway.server import Gateway


def us(xs: list[float] | np.ndarray) -> str:
    a = np.asarray(xs) * 1e6
    return f"median {np.median(a):.1f} us, p99 {np.percentile(a, 99):.1f} us"


def ms(xs: list[float]) -> str:
    a = np.asarray(xs) * 1e3
    return f"median {np.median(a):.1f} ms, p95 {np.percentile(a, 95):.1f} ms ({len(a)} scans)"


def run(what: str, seconds: float, port: int) -> None:
    state = Path(tempfile.mkdtemp(prefix="rgw-bench-nav-"))
    b = SimBackend(speed=0, navigation=what != "baseline")
    gw = Gateway(b, listen=[f"tcp/127.0.0.1:{port}"], state_dir=state)
    stack = next((p for p in gw.providers if type(p).__name__ == "NavStack"), None)
    try:
        with connect(f"tcp/127.0.0.1:{port}", timeout=30) as robot:
            if what == "mapping":
                r = robot.action(
                    "/supervisor/change_system_mode", {"target_mode": {"mode": 3}}, timeout=60
                )
                assert r.result.success, r.result.message
                robot.call("/mapping_node/set_map_name", {"map_name": "bench"})
                assert robot.call("/mapping_node/start_mapping").success
            time.sleep(1.0)
            b.control_times = []
            wall0, sim0 = time.perf_counter(), b.robot.time
            while time.perf_counter() - wall0 < seconds:
                robot.publish("/control/cmd_vel", {"angular": {"z": 0.4}})
                time.sleep(0.05)
            rtf = (b.robot.time - sim0) / (time.perf_counter() - wall0)
            ct = b.control_times
            b.control_times = None
            line = f"- {what}: control loop {us(ct)}, real-time factor {rtf:.1f}x"
            if stack is not None and stack.engine is not None:
                ut = stack.engine.call("update_times")
                kind = "particle filter update" if what == "localization" else "SLAM update"
                line += f"; {kind} per scan: {ms(ut)}"
            print(line, flush=True)
    finally:
        gw.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--port", type=int, default=7461)
    a = ap.parse_args()
    print(f"# navigation: {machine()}")
    for what in ("baseline", "localization", "mapping", "baseline"):
        run(what, a.seconds, a.port)


if __name__ == "__main__":
    main()
