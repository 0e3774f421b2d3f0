"""CPU time of the control loop, one thread, no Zenoh: what the loop costs, apart from
the machine's load.

    PYTHONPATH=. python bench/loop_cpu.py [--cycles 6000]

Builds the MuJoCo backend without starting it and runs its cycle by hand, both arms
going back and forth along 8 cm lines (BothArms MoveLine, planned in this thread between
cycles, outside the timings). Per cycle it takes the thread's CPU time
(``time.thread_time``, which other processes' load does not inflate, as wall time on a
shared machine is) of:

* the control loop proper: read the joints, the controller's cycle, write the torques;
* the whole simulated cycle: the above, the hands' and base's servos (every other
  cycle) and the MuJoCo step (the publications are left out: no gateway here);
* one stream frame: checking it on the caller's side (``stream_frame``) and applying it
  as the loop does first thing in a cycle (the inbox), a joint stream on the left arm.

It imports only the backend's constructor and attributes that existed before the
controller core was split out (``robot``, ``controller``, ``periphery``), so
``bench/compare.py --same-script`` runs it on an older checkout too.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from backends.sim import SimBackend
from schemas import MoveRobot_Goal


def us(xs: list[float]) -> str:
    a = np.asarray(xs) * 1e6
    return f"median {np.median(a):.1f} us, p99 {np.percentile(a, 99):.1f} us"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=6000)
    a = ap.parse_args()
    b = SimBackend(speed=0)
    robot, ctl, per = b.robot, b.controller, b.periphery
    clock = time.thread_time
    control: list[float] = []
    whole: list[float] = []

    def cycle(k: int) -> None:
        c0 = clock()
        t, q, qd, _ = robot.read()
        tau, enabled = ctl.update(t, q, qd)
        robot.write(tau, enabled)
        c1 = clock()
        if k % 2 == 0:
            per.update(t, 2 * robot.dt)
        robot.step()
        c2 = clock()
        control.append(c1 - c0)
        whole.append(c2 - c0)

    for k in range(200):  # past Init
        cycle(k)
    control.clear()
    whole.clear()
    home = b.kin.ee_pose(robot.read()[1].copy())
    out = list(home)
    out[0] += 0.08
    out[7] += 0.08
    k = 0
    while len(control) < a.cycles:
        for target in (out, home):
            m = ctl.submit(MoveRobot_Goal(type="MoveLine", motion_group="BothArms", target=target))
            while not m.done.is_set():
                cycle(k)
                k += 1
            assert m.success, m.message
    print(f"- control loop proper (read, controller, write), CPU: {us(control)}")
    print(f"- whole cycle (and servos, MuJoCo step), CPU: {us(whole)}")

    m = ctl.submit(MoveRobot_Goal(type="StartJointStreaming", motion_group="Primary"))
    while not m.done.is_set():
        cycle(k)
        k += 1
    base = robot.read()[1][6:13].copy()
    frame: list[float] = []
    for i in range(2000):
        x = base.copy()
        x[0] += 0.1 * np.sin(i / 200)
        t, q, qd, _ = robot.read()
        c0 = clock()
        ctl.stream_frame(m.request_id, x.tolist(), False)  # a client thread's part
        ctl._process_inbox(t)  # the loop's part, as update() starts
        frame.append(clock() - c0)
        tau, enabled = ctl.update(t, q, qd)
        robot.write(tau, enabled)
        robot.step()
    print(f"- stream frame, checked and applied to the tracker, CPU: {us(frame)}")


if __name__ == "__main__":
    main()
