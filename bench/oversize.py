"""The 1 kHz loop while a client sends 100 MB requests (issue 9, item 2), and single
requests of 30 and 200 MB against joint feedback (issue 23, item 10).

    python bench/oversize.py [--seconds 10] [--mb 100] [--unprotected]
    python bench/oversize.py --requests 30,200 [--repeat 2]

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

``--requests`` sends one ``set_property`` request of each size, 3 s apart, twice: from
a plain Zenoh session (what any client can send: the gateway's Zenoh limit drops it, the
query times out) and through the SDK (refused before it is sent). A third process
follows ``/feedback/joint`` as a client sees it; for each request it reports the longest
feedback gap in the 3 s before (the baseline) and from the request to 1 s after its
answer, the longest gap between two loop cycles in the same windows, how long the answer
took and what it was, and the CPU time the gateway's threads spent meanwhile, by name
(Zenoh's ``rx-*`` threads receive; ``python`` are the interpreter's, the loop's among
them).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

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


def zsession(loc: str) -> Any:
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([loc]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


def observer(loc: str, out: str) -> None:
    """Wall-clock arrival times of joint feedback, written to ``out`` at ``out.stop``."""
    s = zsession(loc)
    times: list[float] = []
    s.declare_subscriber("feedback/joint_sim", lambda _s: times.append(time.time()))
    while not Path(out + ".stop").exists():
        time.sleep(0.1)
    Path(out).write_text(json.dumps(times))
    s.close()


def requester(loc: str, sizes: list[float], repeat: int) -> None:
    """One request per size and way, 3 s apart; prints a JSON list of what happened."""
    from gateway.client import PayloadError, connect

    s = zsession(loc)
    robot = connect(loc, timeout=20)
    marks = []
    for _ in range(repeat):
        for way in ("zenoh", "sdk"):
            for mb in sizes:
                value = "0.5" + " " * int(mb * 1e6)  # valid but for its size
                time.sleep(3.0)
                t0 = time.time()
                if way == "zenoh":
                    body = json.dumps({"property_type": "SpeedRatio", "value": value}).encode()
                    answer = "no reply"
                    for r in s.get("control/set_property_sim", payload=body, timeout=10.0):
                        raw = (r.ok or r.err).payload.to_bytes()  # type: ignore[union-attr]
                        answer = raw[:80].decode("utf-8", "replace")
                else:
                    try:
                        robot.call(
                            "/control/set_property",
                            {"property_type": "SpeedRatio", "value": value},
                            timeout=10.0,
                        )
                        answer = "accepted"
                    except PayloadError as e:
                        answer = f"PayloadError({e.code!r}, {e.message!r})"
                    except Exception as e:
                        answer = repr(e)
                marks.append({"way": way, "mb": mb, "t0": t0, "t1": time.time(), "answer": answer})
                del value
    time.sleep(3.0)
    robot.close()
    s.close()
    print("MARKS " + json.dumps(marks), flush=True)


class ThreadCpu:
    """CPU seconds of this process's threads, by thread name, sampled every 0.1 s."""

    def __init__(self) -> None:
        import os
        import threading

        self.samples: list[tuple[float, dict[tuple[str, str], float]]] = []
        self._tck = os.sysconf("SC_CLK_TCK")
        self._stop = threading.Event()
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self) -> None:
        import os

        while not self._stop.wait(0.1):
            snap = {}
            for tid in os.listdir("/proc/self/task"):
                try:
                    st = Path(f"/proc/self/task/{tid}/stat").read_text()
                except OSError:
                    continue
                comm, rest = st[st.index("(") + 1 : st.rindex(")")], st[st.rindex(")") + 2 :]
                f = rest.split()
                snap[(tid, comm)] = (int(f[11]) + int(f[12])) / self._tck
            self.samples.append((time.time(), snap))

    def between(self, t0: float, t1: float) -> dict[str, float]:
        a = min(self.samples, key=lambda x: abs(x[0] - t0))[1]
        b = min(self.samples, key=lambda x: abs(x[0] - t1))[1]
        out: dict[str, float] = {}
        for k, v in b.items():
            name = k[1].rstrip("0123456789")  # rx-0, rx-1 ... as rx-
            out[name] = out.get(name, 0.0) + v - a.get(k, 0.0)
        return {k: round(v, 2) for k, v in sorted(out.items()) if v >= 0.01}

    def close(self) -> None:
        self._stop.set()


def longest_gap(times: list[float], t0: float, t1: float) -> float:
    a = [t for t in times if t0 <= t <= t1]
    return max((y - x for x, y in itertools.pairwise(a)), default=float("nan")) * 1e3


def requests(sizes: list[float], repeat: int) -> None:
    import os
    import tempfile

    from backends.sim import SimBackend
    from gateway.server import Gateway

    loc = f"tcp/127.0.0.1:{free_port()}"
    b = SimBackend(speed=1.0, navigation=False)
    gw = Gateway(b, listen=[loc])
    walls: list[float] = []
    b.on_cycle(lambda _p: walls.append(time.time()))
    cpu = ThreadCpu()
    out = os.path.join(tempfile.mkdtemp(prefix="oversize-"), "feedback.json")
    try:
        time.sleep(1.0)
        obs = subprocess.Popen([sys.executable, __file__, "--observer", loc, out])
        time.sleep(2.0)
        args = [sys.executable, __file__, "--requester", loc, str(repeat), *map(str, sizes)]
        r = subprocess.run(args, capture_output=True, text=True, timeout=900)
        Path(out + ".stop").touch()
        obs.wait(60)
        if "MARKS " not in r.stdout:
            raise SystemExit(f"the requester failed: {r.stderr[-2000:]}")
        feedback = json.loads(Path(out).read_text())
        print(
            "| way | MB | answer after | answer | feedback gap before / during | loop gap "
            "before / during | gateway CPU during (s, by thread) |\n|---|---|---|---|---|---|---|"
        )
        for m in json.loads(r.stdout.split("MARKS ", 1)[1]):
            t0, t1 = m["t0"], m["t1"]
            before, during = (t0 - 2.9, t0), (t0, t1 + 1.0)
            print(
                f"| {m['way']} | {m['mb']:g} | {t1 - t0:.2f} s | {m['answer'][:90]} | "
                f"{longest_gap(feedback, *before):.0f} / {longest_gap(feedback, *during):.0f} ms"
                f" | {longest_gap(walls, *before):.0f} / {longest_gap(walls, *during):.0f} ms"
                f" | {cpu.between(*during)} |"
            )
    finally:
        cpu.close()
        gw.close()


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
    if len(sys.argv) > 1 and sys.argv[1] == "--observer":
        observer(sys.argv[2], sys.argv[3])
        return
    if len(sys.argv) > 1 and sys.argv[1] == "--requester":
        requester(sys.argv[2], [float(x) for x in sys.argv[4:]], int(sys.argv[3]))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--mb", type=float, default=100.0)
    ap.add_argument("--unprotected", action="store_true")
    ap.add_argument("--requests", help="sizes in MB, comma-separated: one request each")
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    if a.requests:
        sizes = [float(x) for x in a.requests.split(",")]
        print(f"# oversize requests: {machine()}; load average {os.getloadavg()}")
        requests(sizes, a.repeat)
        print(f"# load average after: {os.getloadavg()}")
        return
    what = "UNPROTECTED (limits lifted)" if a.unprotected else "with the input limits"
    print(f"# oversize: {machine()}; {a.mb:g} MB requests, {what}")
    run(a.seconds, a.mb, a.unprotected)


if __name__ == "__main__":
    main()
