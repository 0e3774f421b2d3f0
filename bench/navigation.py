"""The navigation stack: estimator cost and what it costs the 1 kHz loop.

    python bench/navigation.py [--seconds 20] [--only planner|navigating]

Runs of the sim at ``speed=0`` (as fast as it can), the base turning in place at 0.4
rad/s by ``/control/cmd_vel`` (so the filter and SLAM update on every scan): without the
navigation stack (the baseline, before and after), with localization on the reference
map ``room``, and with mapping. For each: the control loop proper per cycle (read,
controller, write, as bench/control.py measures it), median and p99 (goal: p99 < 1 ms),
and the headless real-time factor (goal: >= 2x with localization); with the stack, the
estimator's time per scan in its own process (particle filter or SLAM update), median
and p95. ``navigating``: goals to and fro through the doorway by
``robot.base.navigate_to``, the same loop figures, the plan time and the controller's
tick in the estimators' process, and the control rate in the robot's time (goal: >= 20
Hz). Before the runs, the global planner alone on the room map (goal: <= 50 ms).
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


def ms(xs: list[float], what: str = "scans") -> str:
    a = np.asarray(xs) * 1e3
    return f"median {np.median(a):.1f} ms, p95 {np.percentile(a, 95):.1f} ms ({len(a)} {what})"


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
            goals = 0
            while time.perf_counter() - wall0 < seconds:
                if what == "navigating":  # to and fro through the doorway
                    x, y, yaw = TRIP[goals % len(TRIP)]
                    goals += 1
                    nav = robot.base.navigate_to(x, y, yaw)
                    nav.wait(max(0.1, seconds - (time.perf_counter() - wall0)))
                    nav.cancel()
                    continue
                robot.publish("/control/cmd_vel", {"angular": {"z": 0.4}})
                time.sleep(0.05)
            rtf = (b.robot.time - sim0) / (time.perf_counter() - wall0)
            ct = b.control_times
            b.control_times = None
            line = f"- {what}: control loop {us(ct)}, real-time factor {rtf:.1f}x"
            if stack is not None and stack.engine is not None:
                ut = stack.engine.call("update_times")
                kind = "SLAM update" if what == "mapping" else "particle filter update"
                line += f"; {kind} per scan: {ms(ut)}"
            if what == "navigating" and stack is not None and stack.engine is not None:
                st = stack.engine.call("nav_stats")
                navr = next(p for p in gw.providers if type(p).__name__ == "Navigator")
                ticks = np.diff(np.asarray(navr.cmd_times))
                ticks = ticks[ticks < 1.0]  # not the pauses between goals
                line += (
                    f"; {goals} goals; plans in the process {ms(st['plan_s'], 'plans')}; "
                    f"controller tick {ms(st['tick_s'], 'ticks')}; "
                    f"control rate {1 / np.median(ticks):.1f} Hz "
                    f"of the robot's time (p95 interval {np.percentile(ticks, 95) * 1e3:.0f} ms)"
                )
            print(line, flush=True)
    finally:
        gw.close()


TRIP = ((3.8, -0.25, 0.6), (0.0, 0.0, 0.0))


def planner(repeats: int) -> None:
    """The global planner alone on the room's reference map (5 cm), goals through the
    doorway and across the room, from the start pose."""
    from backends.navstack.costmap import Costmap
    from backends.navstack.planner import GlobalPlanner
    from backends.sim.reference_map import reference_map, scene_model

    grid = reference_map(scene_model("room"))
    t0 = time.perf_counter()
    cm = Costmap(grid)
    build = time.perf_counter() - t0
    pl = GlobalPlanner()
    times: list[float] = []
    for _ in range(repeats):
        for goal in ((3.8, -0.25), (4.0, 1.5), (-2.2, -2.0), (-2.0, 2.2), (4.3, -0.5)):
            t0 = time.perf_counter()
            pl.plan(cm, (0.0, 0.0), goal)
            times.append(time.perf_counter() - t0)
    h, w = grid.cells.shape
    print(
        f"- global plan on the room map ({w} x {h} cells at {grid.resolution} m): "
        f"{ms(times, 'plans')}; costmap build {build * 1e3:.1f} ms",
        flush=True,
    )
    # a box on the straight way to the doorway (as in tests/test_nav_goals.py): the
    # grid's path enters the doorway at an angle the outline does not fit, so the
    # heading lattice plans (its graph rebuilt each time, as after a costmap change)
    from backends.navstack.map_store import OCCUPIED

    cx = np.floor((np.array([1.4, 1.8]) - grid.origin[0]) / grid.resolution).astype(int)
    cy = np.floor((np.array([-0.2, 0.2]) - grid.origin[1]) / grid.resolution).astype(int)
    grid.cells[cy[0] : cy[1] + 1, cx[0] : cx[1] + 1] = OCCUPIED
    cm = Costmap(grid)
    times = []
    for _ in range(repeats):
        cm.version += 1  # a new costmap version: the lattice is rebuilt
        t0 = time.perf_counter()
        pl.plan(cm, (0.1, 0.0), (3.8, -0.25), 0.0)
        times.append(time.perf_counter() - t0)
        assert pl.last_search == "lattice"
    print(f"- the same around a box into the doorway (heading lattice): {ms(times, 'plans')}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--port", type=int, default=7461)
    ap.add_argument("--only", choices=("planner", "navigating"), default=None)
    a = ap.parse_args()
    print(f"# navigation: {machine()}")
    planner(10)
    if a.only == "planner":
        return
    runs = ("baseline", "navigating", "baseline")
    if a.only is None:
        runs = ("baseline", "localization", "mapping", "navigating", "baseline")
    for what in runs:
        run(what, a.seconds, a.port)


if __name__ == "__main__":
    main()
