"""Recording must not disturb the robot: the 1 kHz loop and the gateway's CPU with and
without ``rgw record`` taking everything the simulation publishes.

    python bench/record.py [--seconds 10] [--rounds 2]

The gateway runs the simulation at real time in this process; ``rgw record`` (every
topic but the cameras) runs as its own process, as a user runs it. Phases alternate
(idle, a bare listener that subscribes to everything and discards it, recording, and
again) so that a change in the machine's load shows
in both. Reported per phase: the control loop proper (read, controller, write: what
``bench/control.py`` measures) median and p99, this process's CPU (the gateway and the
simulation), and for recordings the recorder's CPU and what it wrote.
"""

from __future__ import annotations

import argparse
import resource
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from backends.sim import SimBackend
from bench.common import machine
from gateway.server import Gateway

ROOT = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


LISTENER = """
import sys, time, zenoh
from gateway.transport.config import open_session
s = open_session("client", connect=[sys.argv[1]])
n = [0]
sub = s.declare_subscriber("**", lambda sample: n.__setitem__(0, n[0] + 1))
print("recording (a listener)", file=sys.stderr, flush=True)
sys.stdin.read()
sub.undeclare()
s.close()
print(f"recorded {n[0]} samples, discarded", file=sys.stderr, flush=True)
"""


def phase(
    b: SimBackend, seconds: float, record_to: Path | None, ep: str, listener: bool = False
) -> dict[str, float]:
    proc = None
    if listener:
        proc = subprocess.Popen(
            [sys.executable, "-c", LISTENER, ep],
            cwd=ROOT,
            stdin=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stderr is not None
        proc.stderr.readline()
    elif record_to is not None:
        proc = subprocess.Popen(
            [sys.executable, "-m", "cli.main", "record", "-o", str(record_to), "-e", ep],
            cwd=ROOT,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert line.startswith("recording"), line
    child0 = children_cpu()
    b.control_times = []
    cpu0, wall0 = time.process_time(), time.perf_counter()
    time.sleep(seconds)
    cpu = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    ct = np.asarray(b.control_times) * 1e6
    b.control_times = None
    out = {"median": float(np.median(ct)), "p99": float(np.percentile(ct, 99)), "cpu": cpu}
    if proc is not None:
        if not listener:
            proc.send_signal(signal.SIGINT)
        try:  # the listener stops when its input ends
            _, tail = proc.communicate("" if listener else None, timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, tail = proc.communicate()
        out["recorder_cpu"] = (children_cpu() - child0) / seconds  # start-up included
        out["file_mb"] = record_to.stat().st_size / 1e6 if record_to else 0.0
        summary = [ln for ln in tail.splitlines() if ln.startswith("recorded ")]
        out["summary"] = summary[-1] if summary else tail.strip()  # type: ignore[assignment]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    print(f"# record: {machine()}")
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    b = SimBackend(speed=1.0)
    gw = Gateway(b, listen=[ep])
    results: dict[str, list[dict[str, float]]] = {"idle": [], "listener": [], "recording": []}
    try:
        time.sleep(2.0)
        with tempfile.TemporaryDirectory() as tmp:
            for r in range(a.rounds):
                results["idle"].append(phase(b, a.seconds, None, ep))
                results["listener"].append(phase(b, a.seconds, None, ep, listener=True))
                f = Path(tmp) / f"bench-{r}.mcap"
                results["recording"].append(phase(b, a.seconds, f, ep))
    finally:
        gw.close()
    for name, rs in results.items():
        for r in rs:
            extra = ""
            if "recorder_cpu" in r:
                extra = (
                    f"; recorder {r['recorder_cpu']:.0%} of a core, {r['file_mb']:.1f} MB file;"
                    f" {r['summary']}"
                )
            print(
                f"- {name}: control loop median {r['median']:.1f} us, p99 {r['p99']:.1f} us; "
                f"gateway process {r['cpu']:.0%} of a core{extra}"
            )
    for key in ("p99", "cpu"):
        idle = statistics.median(r[key] for r in results["idle"])
        lis = statistics.median(r[key] for r in results["listener"])
        rec = statistics.median(r[key] for r in results["recording"])
        print(
            f"- median {key}: idle {idle:.3g}, a bare listener {lis:.3g}, recording {rec:.3g} "
            f"(recording / idle {rec / idle:.2f}, recording / listener {rec / lis:.2f})"
        )


if __name__ == "__main__":
    main()
