"""Auto charging from anywhere in the room: success rate and time.

    python bench/docking.py [--runs 10] [--port 7461]

One simulated robot (``speed=0``: as fast as the machine allows) on the reference map
``room``. First the charging pose is saved: ``/control/nav2_pose`` to 0.85 m in front of
the dock, ``/save_charging_pose``. Then, for each of ``--runs`` starts spread over both
rooms (beyond the doorway too): off the dock (``/control/ctrl_pose`` 0.5 m forward),
``/control/nav2_pose`` to the start, then ``/auto_charing`` ``{force: false}``, timed in
the robot's time and in wall time; a run succeeds when the goal succeeds and the sim's
contact check (``_sim/charging``) says the contacts touch. A protective stop (which
fails its run) is cleared before the next run. MuJoCo's contacts are watched every
cycle: any of the robot's geoms touching the world (a wall, the table's leg, the shelf;
not the floor, not the dock, which the charging contacts touch) is counted, with the
pair. Prints each run and the success rate, median and worst time, touches and stops.
"""

from __future__ import annotations

import argparse
import math
import socket
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import mujoco
import numpy as np

from backends.sim import SimBackend
from backends.sim.world import DOCK, DOCK_HALF
from bench.common import machine
from gateway.client import Robot, connect
from gateway.server import Gateway
from schemas import NavigationStatus

#: starts (x, y, yaw) over the room: the middle, by the table, the doorway, beyond it
STARTS = [
    (0.0, 0.0, 0.0),
    (1.0, -1.8, 1.0),
    (2.2, 0.0, 0.0),
    (4.0, 1.5, -2.0),
    (3.8, -0.6, 2.5),
    (-0.5, 1.6, -1.0),
    (-2.0, 1.5, 0.0),
    (0.5, -2.2, 3.0),
    (1.0, 0.6, -0.5),
    (-1.0, -0.6, 2.0),
]


def pose(x: float, y: float, yaw: float, sec: int, frame: str = "map") -> dict[str, object]:
    return {
        "header": {"frame_id": frame, "stamp": {"sec": sec}},
        "pose": {
            "position": {"x": x, "y": y},
            "orientation": {"z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
        },
    }


class Goals:
    def __init__(self, robot: Robot) -> None:
        self.last: dict[int, NavigationStatus] = {}
        self.sub = robot.node.subscribe("_gateway/navigation", NavigationStatus, self._on)

    def _on(self, s: NavigationStatus) -> None:
        self.last[s.goal_stamp.sec] = s

    def wait(self, sec: int, timeout: float = 300.0) -> NavigationStatus:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            s = self.last.get(sec)
            if s is not None and s.state in ("reached", "failed", "canceled"):
                return s
            time.sleep(0.01)
        raise TimeoutError(f"goal {sec} did not end")


class Touches:
    """The robot's geoms touching the static world (not the floor, not the dock),
    from MuJoCo's contacts each cycle: (time, robot geom, world geom)."""

    def __init__(self, b: SimBackend) -> None:
        m = b.robot.model
        root = m.body_rootid[m.body("base").id]
        self.model = m
        self.data = b.robot.data
        self.robot = {g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == root}
        self.world = {
            g
            for g in range(m.ngeom)
            if m.body_weldid[m.geom_bodyid[g]] == 0
            and m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
            and m.geom(g).name != "dock"
        }
        self.seen: list[tuple[float, str, str]] = []
        b.on_cycle(self._check)

    def _check(self, _: object) -> None:
        d = self.data
        for c in d.contact[: d.ncon]:
            a, b = int(c.geom1), int(c.geom2)
            if a in self.world:
                a, b = b, a
            if a in self.robot and b in self.world:
                m = self.model
                name = m.geom(a).name or m.body(m.geom_bodyid[a]).name
                self.seen.append((float(d.time), name, m.geom(b).name))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--runs", type=int, default=len(STARTS))
    ap.add_argument("--port", type=int, default=0)
    args = ap.parse_args()
    port = args.port or free_port()
    print(f"# docking: {machine()}")
    b = SimBackend(speed=0, navigation=True, cameras=None)
    touches = Touches(b)
    gw = Gateway(b, listen=[f"tcp/127.0.0.1:{port}"], state_dir=Path(tempfile.mkdtemp()))
    try:
        with connect(f"tcp/127.0.0.1:{port}", timeout=30) as robot:
            goals = Goals(robot)
            time.sleep(1.0)
            face_x = DOCK[0] + DOCK_HALF[0]
            robot.publish("/control/nav2_pose", pose(face_x + 0.31 + 0.85, DOCK[1], math.pi, 1))
            s = goals.wait(1)
            assert s.state == "reached", s.reason
            r = robot.call("/save_charging_pose", {})
            assert r.success, r.message
            print(f"# {r.message}")
            sim_t: list[float] = []
            wall_t: list[float] = []
            ok = 0
            stops = 0
            for k, start in enumerate(STARTS[: args.runs]):
                n_touch = len(touches.seen)
                sec = 100 + 2 * k
                if b.charging.state(b.now()).charging:  # off the dock first
                    robot.publish("/control/ctrl_pose", pose(0.5, 0.0, 0.0, sec, ""))
                    goals.wait(sec)
                if b.in_protective_stop():  # a failed run does not fail the next ones
                    stops += 1
                    robot.call("/control/set_property", {"property_type": "ClearError"})
                robot.publish("/control/nav2_pose", pose(*start, sec + 1))
                s = goals.wait(sec + 1)
                t0, w0 = b.robot.time, time.monotonic()
                res = robot.action("/auto_charing", {"force": False}, timeout=600)
                dt, dw = b.robot.time - t0, time.monotonic() - w0
                touch = b.charging.state(b.now())
                good = bool(res.result.result) and touch.charging
                ok += good
                if good:
                    sim_t.append(dt)
                    wall_t.append(dw)
                print(
                    f"run {k + 1}: start {start} (reached: {s.state}), "
                    f"{'docked' if good else 'FAILED'} in {dt:.1f} s robot time ({dw:.1f} s wall); "
                    f"contacts along {touch.along * 100:.1f} cm, lateral "
                    f"{touch.lateral * 100:.1f} cm, angle {math.degrees(touch.angle):.1f} deg; "
                    f"{res.result.message}; touches of the world {len(touches.seen) - n_touch}"
                    f" {touches.seen[n_touch:][:3] or ''}"
                    f"{'; PROTECTIVE STOP' if b.in_protective_stop() else ''}"
                )
            n = min(args.runs, len(STARTS))
            stops += b.in_protective_stop()
            print(
                f"success {ok}/{n}; protective stops {stops}; touches of the world "
                f"{len(touches.seen)} (robot geom, world geom: "
                f"{sorted({(a, w) for _, a, w in touches.seen})})"
            )
            if sim_t:
                print(
                    f"time to dock, robot time: median {np.median(sim_t):.1f} s, worst "
                    f"{max(sim_t):.1f} s; wall: median {np.median(wall_t):.1f} s"
                )
    finally:
        gw.close()


if __name__ == "__main__":
    main()
