"""The 1 kHz loop while a client sends 100 MB requests (issue 9, item 2).

    python bench/oversize.py [--seconds 10] [--mb 100] [--unprotected]

The simulated robot runs at real time in this process; an attacker in another process
(so that it does not share this one's GIL) sends ``--mb`` MB ``set_property`` requests
and command samples, back to back, over loopback Zenoh. Phases alternate, quiet then
under attack, twice, and each reports:

* the control loop proper per cycle (read, controller, write: what ``bench/control.py``
  calls the loop's p99), median and p99;
* the whole cycle and the longest wall-clock gap between two cycles;
* simulated time lost: wall time elapsed minus simulated time elapsed;
* how many oversize requests the attacker got out, and what came back.

``--unprotected`` runs the same with the input limits and Zenoh's message limit lifted
(what the gateway did before the fix), for comparison.
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from bench.common import machine


def attacker(loc: str, mb: float, seconds: float) -> None:
    """Send oversize requests and commands until ``seconds`` have passed; print a summary."""
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([loc]))
    s = zenoh.open(c)
    big = b'{"property_type": "SpeedRatio", "value": "' + b"1," * int(mb * 5e5) + b'"}'
    sent = {"queries": 0, "puts": 0, "timeouts": 0, "errors": 0, "reply_bytes": 0}
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        got = False
        for r in s.get("control/set_property_sim", payload=big, timeout=2.0):
            body = (r.ok or r.err).payload.to_bytes()  # type: ignore[union-attr]
            if body.strip().lower() == b"timeout":
                break
            sent["reply_bytes"] += len(body)
            sent["errors"] += r.err is not None
            got = True
        sent["queries"] += 1
        sent["timeouts"] += not got
        s.put(
            "control/joint_position_sim",
            big,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        sent["puts"] += 1
    s.close()
    print(json.dumps(sent), flush=True)


def free_port() -> int:
    with socket.socket() as so:
        so.bind(("127.0.0.1", 0))
        return int(so.getsockname()[1])


def us(xs: list[float]) -> str:
    a = np.asarray(xs) * 1e6
    return f"median {np.median(a):.1f} us, p99 {np.percentile(a, 99):.1f} us"


def run(seconds: float, mb: float, unprotected: bool) -> None:
    import gateway.server
    import gateway.transport.node
    from backends.sim import SimBackend
    from gateway.server import Gateway

    if unprotected:  # what the gateway did before: no length check, Zenoh's 1 GiB
        gateway.transport.node.INPUT_LIMITS = dict.fromkeys(  # type: ignore[misc]
            ("command", "service", "goal", "action", "gateway"), 1 << 40
        )
        gateway.server.ZENOH_MAX_MESSAGE = 1 << 30  # type: ignore[misc]
    port = free_port()
    loc = f"tcp/127.0.0.1:{port}"
    b = SimBackend(speed=1.0)
    gw = Gateway(b, listen=[loc])
    walls: list[float] = []
    b.on_cycle(lambda _p: walls.append(time.perf_counter()))
    try:
        time.sleep(1.0)
        for phase in ("quiet", "attack", "quiet", "attack"):
            b.control_times, b.cycle_times = [], []
            walls.clear()
            wall0, sim0 = time.perf_counter(), b.plant.time
            proc = None
            if phase == "attack":
                proc = subprocess.Popen(
                    [sys.executable, __file__, "--attacker", loc, str(mb), str(seconds)],
                    stdout=subprocess.PIPE,
                    text=True,
                )
                out, _ = proc.communicate(timeout=seconds + 60)
            else:
                time.sleep(seconds)
            wall, sim = time.perf_counter() - wall0, b.plant.time - sim0
            cc, ct = list(b.control_times), list(b.cycle_times)
            gaps = np.diff(np.asarray(walls)) if len(walls) > 1 else np.zeros(1)
            print(
                f"- {phase}: control loop {us(cc)}; whole cycle {us(ct)}; longest gap "
                f"between cycles {gaps.max() * 1e3:.1f} ms; simulated time lost "
                f"{max(0.0, wall - sim):.2f} s of {wall:.1f} s"
                + (f"; attacker: {out.strip()}" if proc is not None else "")
            )
    finally:
        b.control_times = b.cycle_times = None
        gw.close()


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--attacker":
        attacker(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--mb", type=float, default=100.0)
    ap.add_argument("--unprotected", action="store_true")
    a = ap.parse_args()
    what = "UNPROTECTED (limits lifted)" if a.unprotected else "with the input limits"
    print(f"# oversize: {machine()}; {a.mb:g} MB requests, {what}")
    run(a.seconds, a.mb, a.unprotected)


if __name__ == "__main__":
    main()
