"""The dead-man: SIGKILL of a ``stop_on_loss`` client to a standstill (issue 9).

    python bench/deadman.py [--runs 10]

The simulated robot runs at real time in this process (its physics is the ground
truth). Each run starts a client process (``tests/deadman_client.py``) with
``connect(..., stop_on_loss=True)``: it starts a long left-arm MoveJoint (SpeedRatio
0.15) and drives the base forward at 0.3 m/s with cmd_vel at 20 Hz. Once the arm and
the base are moving, the client is killed with SIGKILL. Reported per run, from the kill:

* ``event``: wall time to the ``client_lost`` record on ``_gateway/events``;
* ``arm`` and ``base``: robot time until the left arm's joints stay below 0.02 rad/s
  and the wheels below 0.02 m/s (the base needs 0.375 s at its 0.8 m/s^2 limit);
* ``standstill``: robot time until both hold. Goal: <= 1 s (the cmd_vel watchdog alone
  would take 0.5 + 0.375 s for the base and never stop the arm).

Between runs the arm goes back home at full speed.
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
from gateway.robot import HOME
from gateway.server import Gateway
from schemas import JOINT_NAMES, Event
from tests.conftest import free_port, locator
from tests.sim_helpers import prop, recording, sim_until
from tests.test_deadman import (
    ARM_REST,
    BASE_REST,
    LEFT,
    Sample,
    kill,
    rest_from,
    sample,
    start_client,
)


def settled(samples: list[Sample], t0: float, col: int, limit: float) -> float:
    """Robot time from ``t0`` until column ``col`` stays below ``limit`` (nan: never)."""
    rest = rest_from(samples, t0, lambda s: s[col] < limit)
    return float("nan") if rest is None else rest - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    a = ap.parse_args()
    port = free_port()
    home_left = [HOME[n] for n in JOINT_NAMES[LEFT]]
    rows: list[tuple[float, float, float, float]] = []
    with tempfile.TemporaryDirectory() as state:
        b = SimBackend(speed=1.0, navigation=False)
        gw = Gateway(b, listen=[locator(port)], state_dir=Path(state))
        try:
            with connect(locator(port), timeout=20) as robot:
                events: list[tuple[float, Event]] = []
                robot.events(lambda e: events.append((time.monotonic(), e)))
                print(f"# deadman: {machine()}; {a.runs} runs", flush=True)
                for i in range(a.runs):
                    prop(robot, "SpeedRatio", "1.0")
                    robot.left_arm.move_joint(home_left).result(timeout=30)
                    prop(robot, "SpeedRatio", "0.15")
                    events.clear()
                    with recording(b, lambda plant: sample(plant, b)) as rec:
                        client = start_client(locator(port), True)
                        try:
                            sim_until(b, lambda: bool(rec.samples) and rec.samples[-1][1] > 0.1)
                            sim_until(b, lambda: rec.samples[-1][2] > 0.25)
                        finally:
                            w_kill = time.monotonic()
                            kill(client)
                        t_kill = b.robot.time
                        sim_until(b, lambda: False, 1.5)
                    lost = [w for w, e in events if e.code == "client_lost"]
                    ev = (lost[0] - w_kill) if lost else float("nan")
                    arm = settled(rec.samples, t_kill, 1, ARM_REST)
                    base = settled(rec.samples, t_kill, 2, BASE_REST)
                    both = max(arm, base)
                    rows.append((ev, arm, base, both))
                    print(
                        f"- run {i + 1}: event {ev * 1e3:.0f} ms (wall), arm {arm:.3f} s, "
                        f"base {base:.3f} s, standstill {both:.3f} s (robot time)",
                        flush=True,
                    )
        finally:
            gw.close()
    arr = np.array(rows)
    for j, what in enumerate(("event (wall)", "arm", "base", "standstill")):
        col = arr[:, j]
        print(f"- {what}: median {np.nanmedian(col):.3f} s, max {np.nanmax(col):.3f} s")


if __name__ == "__main__":
    main()
