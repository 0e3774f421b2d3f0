"""The navigation stack: estimator cost and what it costs the 1 kHz loop.

    python bench/navigation.py [--seconds 20] [--only planner|navigating|goals]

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
``goals`` (alone): 20 goals across the room (:data:`GOALS`): how many are reached, the
final errors against the ground truth (goal: 4 cm, 0.1 rad), contacts, plan times.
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
    # a box on the straight way to the doorway (as in tests/test_nav_goals.py), in the
    # obstacle layer as the lidars mark it: the grid's path enters the doorway at an
    # angle the outline does not fit, so the heading lattice plans, its graph rebuilt
    # each time (a new costmap version, as after each scan that changes the layer)
    cx = np.floor((np.array([1.4, 1.8]) - grid.origin[0]) / grid.resolution).astype(int)
    cy = np.floor((np.array([-0.2, 0.2]) - grid.origin[1]) / grid.resolution).astype(int)
    cm.obstacles[cy[0] : cy[1] + 1, cx[0] : cx[1] + 1] = True
    cm._inflate()
    times, cpu = [], []
    for _ in range(max(repeats, 20)):
        cm.version += 1  # a new costmap version: the lattice is rebuilt
        t0, c0 = time.perf_counter(), time.process_time()
        pl.plan(cm, (0.1, 0.0), (3.8, -0.25), 0.0)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        assert pl.last_search == "lattice"
    print(
        f"- the same around a box into the doorway (heading lattice): {ms(times, 'plans')}; "
        f"CPU time {ms(cpu, 'plans')}",
        flush=True,
    )


#: ``--only goals``: 20 goals across the room, each from where the last one ended: the
#: doorway both ways, beside the table (its top overhangs at 0.71-0.75 m; the reference
#: map has its footprint, so the goals face its edges from where the outline fits: the
#: former (1.8, 0.95) and (1.0, 1.6) are refused at once now, too close for the base),
#: facing walls 0.65 m away, in the other room; then it docks, and the next goal starts
#: docked
GOALS: tuple[tuple[str, float, float, float], ...] = (
    ("through the doorway", 3.8, -0.25, 0.0),
    ("the other room", 4.0, 1.5, 90.0),
    ("back through the doorway", 0.0, 0.0, 180.0),
    ("beside the table, facing its edge (y 1)", 1.8, 0.35, 90.0),
    ("facing the wall (y 3)", 0.5, 2.3, 0.0),
    ("far corner", -2.0, 2.2, 180.0),
    ("beside the dock", -2.2, -2.0, -90.0),
    ("facing the doorway's wall", 2.3, -1.0, 0.0),
    ("through the doorway again", 4.0, -1.0, -90.0),
    ("back, to the middle", 0.5, 0.5, 0.0),
    ("beside the table, facing its edge (x 1.4)", 0.75, 1.6, 0.0),
    ("facing the left wall", -2.35, 0.0, 180.0),
    ("facing the bottom wall", 1.0, -2.35, -90.0),
    ("the other room's corner", 4.35, 2.35, 90.0),
    ("home", 0.0, 0.0, 0.0),
    ("in front of the dock", -1.59, -2.0, 180.0),  # lidar 0.85 m from its face: it docks
    ("from the dock: behind it", -1.0, 1.8, 90.0),
    ("then the middle", 0.5, 0.5, 0.0),
    ("then beside the dock", -1.0, -2.0, 0.0),
    ("home again", 0.0, 0.0, 0.0),
)
#: the stack's own tolerances (docs/navigation.md): what "reached" should mean
TOLERANCE = (0.04, 0.1)


def goals(port: int) -> None:
    """The 20 goals of :data:`GOALS` through ``robot.base.navigate_to``: each one's
    outcome, its final error against the simulator's ground truth, the contacts of the
    robot with anything but the floor while it ran; the plan times in the estimators'
    process. Goals after "in front of the dock" start docked (``/auto_charing``, after
    ``/save_charging_pose`` there); a protective stop is cleared before the next goal."""
    import math

    import mujoco

    from backends.navstack.se2 import wrap, yaw_of_quaternion

    state = Path(tempfile.mkdtemp(prefix="rgw-bench-goals-"))
    b = SimBackend(speed=0)
    gw = Gateway(b, listen=[f"tcp/127.0.0.1:{port}"], state_dir=state)
    model, data = b.robot.model, b.robot.data
    robot_root = model.body_rootid[model.jnt_bodyid[0]]
    touching: list[int] = [0]
    k = [0]

    def contacts(_: object) -> None:  # every 10th cycle, on the loop's thread
        k[0] += 1
        if k[0] % 10:
            return
        for c in data.contact[: data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = model.body_rootid[model.geom_bodyid[[g1, g2]]]
            if (r1 == robot_root) == (r2 == robot_root):
                continue  # the robot's own parts, or two things of the world
            other = g2 if r1 == robot_root else g1
            if model.geom_type[other] != mujoco.mjtGeom.mjGEOM_PLANE:
                touching[0] += 1
                return

    b.on_cycle(contacts)
    rows = []
    try:
        with connect(f"tcp/127.0.0.1:{port}", timeout=30) as robot:
            time.sleep(1.0)
            for name, x, y, yaw_deg in GOALS:
                touching[0] = 0
                yaw = math.radians(yaw_deg)
                t0 = b.robot.time
                nav = robot.base.navigate_to(x, y, yaw)
                nav.wait(600)
                st = nav.status
                state_ = nav.state
                reason = (
                    st.reason if st is not None else (nav.refusal.message if nav.refusal else "")
                )
                time.sleep(0.5)
                p = robot.next("_sim/ground_truth", timeout=10).pose
                q = p.orientation
                ex = math.hypot(p.position.x - x, p.position.y - y)
                eyaw = abs(wrap(yaw_of_quaternion(q.x, q.y, q.z, q.w) - yaw))
                rows.append((name, (x, y, yaw_deg), state_, ex, eyaw, touching[0],
                             b.robot.time - t0, reason))  # fmt: skip
                print(f"  {name}: {state_}, {ex * 100:.1f} cm, {math.degrees(eyaw):.1f} deg, "
                      f"{touching[0]} contact samples, {b.robot.time - t0:.1f} s; {reason[:90]}",
                      flush=True)  # fmt: skip
                st_robot = robot.next("/feedback/robot_server_state", timeout=10)
                if st_robot.status == "Error":
                    robot.call("/control/set_property", {"property_type": "ClearError"})
                if name == "in front of the dock" and state_ == "reached":
                    r = robot.call("/save_charging_pose", {})
                    docked = robot.action("/auto_charing", {"force": False}, timeout=300)
                    print(f"  save_charging_pose: {r.message[:80]}; auto_charing: "
                          f"{docked.result.message[:80]}", flush=True)  # fmt: skip
            stats = stack_stats(gw)
    finally:
        gw.close()
    ok = [r for r in rows if r[2] == "reached"]
    within = [r for r in ok if r[3] <= TOLERANCE[0] and r[4] <= TOLERANCE[1]]
    err = np.array([(r[3], r[4]) for r in ok]) if ok else np.zeros((0, 2))
    print(
        f"- 20 goals: {len(ok)}/{len(rows)} reached, {len(within)} within 4 cm and 0.1 rad; "
        f"final error of the reached: median {np.median(err[:, 0]) * 100:.1f} cm, "
        f"max {err[:, 0].max() * 100:.1f} cm, median {np.median(err[:, 1]):.3f} rad, "
        f"max {err[:, 1].max():.3f} rad; goals with contacts {sum(1 for r in rows if r[5])}; "
        f"plans in the process {ms(stats, 'plans')}",
        flush=True,
    )
    for r in rows:
        if r[2] != "reached":
            print(f"  not reached: {r[0]} {r[1]}: {r[2]}: {r[7]}")


def stack_stats(gw: Gateway) -> list[float]:
    stack = next((p for p in gw.providers if type(p).__name__ == "NavStack"), None)
    if stack is None or stack.engine is None:
        return [0.0]
    plans: list[float] = stack.engine.call("nav_stats")["plan_s"]
    return plans or [0.0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--port", type=int, default=7461)
    ap.add_argument("--only", choices=("planner", "navigating", "goals"), default=None)
    a = ap.parse_args()
    print(f"# navigation: {machine()}")
    if a.only == "goals":
        goals(a.port)
        return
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
