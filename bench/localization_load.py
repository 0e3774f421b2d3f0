"""Localization under CPU load (issue 23, item 8): the drive of ``tests/test_navigation.py``
with what the estimator said about its health during it.

    python bench/localization_load.py [--runs 2] [--hogs 2]

A gateway on the simulator (``speed=0``: as fast as it goes) in this process; for each
run, a relocalization 0.4 m, -0.3 m and 20 degrees off the truth, then the route of
``test_localization_converges_and_follows_the_ground_truth`` at up to 0.5 m/s. It
reports, from 3 s of driving on, the RMS and worst error of ``/feedback/chassis_pose``
against ``_sim/ground_truth``, the ``_gateway/events`` localization records
(``localization_behind``, ``localization_lost``, ``localization_ok``) of the whole run,
and the samples with an error over 0.3 m while the last record said ok (a confident
wrong pose: what item 8 forbids). ``--hogs N`` starts N ``while True: pass`` processes
(nice 0) for the runs and ends them by pid.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

WRONG_M = 0.3  # an error this large under an "ok" health is a confident wrong pose


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--hogs", type=int, default=2)
    a = ap.parse_args()

    import tempfile

    from backends.navstack.se2 import compose, wrap
    from backends.sim import SimBackend
    from gateway.client import connect
    from gateway.server import Gateway
    from schemas import Event
    from tests.conftest import free_port, locator
    from tests.sim_helpers import sim_wait
    from tests.test_navigation import Poses, drive_to, relocalize, stop

    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(a.hogs)]
    try:
        print(f"# localization under load: {a.hogs} CPU hogs; load {os.getloadavg()}")
        port = free_port()
        b = SimBackend(speed=0.0)
        gw = Gateway(b, listen=[locator(port)], state_dir=Path(tempfile.mkdtemp()))
        try:
            with connect(locator(port), timeout=60) as robot:
                robot.next("/supervisor/system_status", timeout=60)
                robot.next("/feedback/chassis_pose", timeout=60)
                lock = threading.Lock()
                events: list[tuple[int, str]] = []  # (robot ns, code)

                def on_event(e: Event) -> None:
                    if e.source == "/feedback/chassis_pose":
                        with lock:
                            events.append((e.stamp.sec * 10**9 + e.stamp.nanosec, e.code))

                sub = robot.events(on_event)
                for run in range(a.runs):
                    poses = Poses(robot)
                    sim_wait(b, 0.5)
                    with lock:
                        events.clear()
                    truth = poses.latest_truth()
                    t0 = time.monotonic()
                    r = relocalize(robot, compose(truth, (0.4, -0.3, math.radians(20))))
                    t_drive = b.robot.time
                    for wp in [(-1.0, 0.5), (1.0, -1.0), (0.0, 0.0)]:
                        drive_to(b, robot, poses, wp, speed=0.5)
                    stop(b, robot)
                    wall = time.monotonic() - t0
                    since = int((t_drive + 3.0) * 1e9)
                    with poses.lock:
                        pairs = [
                            (k, poses.est[k], poses.truth[k])
                            for k in sorted(poses.est)
                            if k in poses.truth and k >= since
                        ]
                    with lock:
                        evs = sorted(events)
                    err, wrong = [], 0
                    for stamp, e, t in pairs:
                        d = math.dist(e[:2], t[:2])
                        err.append((d, abs(wrap(e[2] - t[2]))))
                        said = [c for s, c in evs if s <= stamp]
                        if d > WRONG_M and (not said or said[-1] == "localization_ok"):
                            wrong += 1
                    x = np.array(err) if err else np.zeros((1, 2))
                    counts = {
                        c: sum(1 for _, k in evs if k == c) for c in sorted({k for _, k in evs})
                    }
                    print(
                        f"- run {run + 1}: relocalized ({r.success}); {len(err)} samples after 3 s"
                        f" of driving; RMS {np.sqrt(np.mean(x[:, 0] ** 2)) * 100:.1f} cm, "
                        f"{np.degrees(np.sqrt(np.mean(x[:, 1] ** 2))):.2f} deg; worst "
                        f"{x[:, 0].max() * 100:.1f} cm; records {counts}; over {WRONG_M} m "
                        f"while ok: {wrong}; {wall:.0f} s wall for {b.robot.time - t_drive:.0f}"
                        f" s simulated; load {os.getloadavg()[0]:.1f}",
                        flush=True,
                    )
                    for s in poses.subs:
                        s.undeclare()
                sub.close()
        finally:
            gw.close()
    finally:
        for h in hogs:
            h.kill()  # the hogs this bench started
            h.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
