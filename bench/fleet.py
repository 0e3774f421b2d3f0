"""What a robot costs a fleet: N ``rgw serve --backend pinocchio`` gateways behind one
``rgw router``, a client subscribed to every robot's joint feedback and calling each.

    python bench/fleet.py [--n 1,2,5,10] [--window 5] [--calls 20] [--router-config FILE]

For each N (the N = 1 row is the baseline of the same run): the gateways start in
namespaces r1..rN, each a peer that connects to the router and listens nowhere; then

* **discovery**: ``discover(router)`` until all N are listed, median of 5 (a fresh
  client session each time, as ``rgw fleet`` opens one);
* **feedback**: one client session subscribed to every robot's ``/feedback/joint``
  (the sim twin) for ``--window`` seconds: messages received per robot per second of
  wall time and per second of the robot's own time (its stamps: the nominal rate when
  nothing is lost), and the robots' clock speed (stamp span / wall span: below 1 when
  the machine cannot run the N 1 kHz loops in real time);
* **round trip**: ``/control/set_property`` SpeedRatio 1.0 (changes nothing) through the
  router, ``--calls`` per robot while the feedback flows, median and p90;
* **CPU and memory**: the router's and each gateway's CPU over the window (psutil,
  % of one core) and the router's memory: its own (USS) and resident (RSS, which also
  counts the gateways' shared-memory segments Zenoh maps into it, 16 MiB each by
  default: shared pages, not the router's).

Prints a Markdown table for docs/performance.md and the load average before and after.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import msgspec
import psutil
import zenoh

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gateway.client import GatewayError, discover  # noqa: E402
from tests.conftest import free_port  # noqa: E402

NO_GOSSIP = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}
MSGPACK = zenoh.Encoding("application/msgpack")


def rgw(folder: Path, name: str, *args: str) -> subprocess.Popen[bytes]:
    log = (folder / f"{name}.log").open("w")
    return subprocess.Popen(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def stop(p: subprocess.Popen[bytes]) -> None:
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def cpu_s(p: psutil.Process) -> float:
    t = p.cpu_times()
    return float(t.user + t.system)


def client(router: str) -> zenoh.Session:
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([router]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


def keys(info: Any, plain: str) -> str:
    return next(str(e.key) for e in info.endpoints if e.plain_name == plain)


def one_n(n: int, window: float, calls: int, router_args: list[str]) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        router = f"tcp/127.0.0.1:{free_port()}"
        robot_conf = folder / "robot.json5"
        robot_conf.write_text(
            json.dumps({"mode": "peer", "listen": {"endpoints": []}, "scouting": NO_GOSSIP})
        )
        procs = [rgw(folder, "router", "router", "--listen", router, *router_args)]
        names = [f"r{k + 1}" for k in range(n)]
        try:
            time.sleep(0.5)
            for ns in names:
                procs.append(
                    rgw(
                        folder,
                        ns,
                        "serve",
                        "--backend",
                        "pinocchio",
                        "--namespace",
                        ns,
                        "--zenoh-config",
                        str(robot_conf),
                        "--connect",
                        router,
                        "--state-dir",
                        str(folder / ns),
                    )
                )
            t0 = time.monotonic()
            robots: list[Any] = []
            while len(robots) < n:
                if time.monotonic() - t0 > 300:
                    raise RuntimeError(f"only {len(robots)} of {n} gateways came up")
                with contextlib.suppress(GatewayError):  # the router is not up yet
                    robots = discover(router, 5.0)
                time.sleep(0.5)
            started = time.monotonic() - t0
            time.sleep(2.0)  # past the start-up's own CPU
            found = []
            for _ in range(5):
                t = time.perf_counter()
                listed = discover(router, 5.0)
                found.append(time.perf_counter() - t)
                assert len(listed) == n, listed
            info = {r.namespace: r.info for r in robots}
            ps = [psutil.Process(p.pid) for p in procs]
            with client(router) as s:
                counts = {ns: 0 for ns in names}
                stamps: dict[str, list[float]] = {ns: [] for ns in names}
                lock = threading.Lock()

                def on(sample: zenoh.Sample, ns: str) -> None:
                    m = msgspec.msgpack.decode(sample.payload.to_bytes())
                    st = m["header"]["stamp"]
                    with lock:
                        counts[ns] += 1
                        stamps[ns].append(st["sec"] + st["nanosec"] * 1e-9)

                subs = [
                    s.declare_subscriber(
                        keys(info[ns], "/feedback/joint"), lambda x, ns=ns: on(x, ns)
                    )
                    for ns in names
                ]
                time.sleep(1.0)
                with lock:
                    for ns in names:
                        counts[ns] = 0
                        stamps[ns].clear()
                cpu0 = [cpu_s(p) for p in ps]
                w0 = time.monotonic()
                rtts: list[float] = []
                req = msgspec.msgpack.encode({"property_type": "SpeedRatio", "value": "1.0"})
                per_call = window / max(1, calls)
                for i in range(calls):
                    for ns in names:
                        key = keys(info[ns], "/control/set_property")
                        t = time.perf_counter()
                        replies = list(s.get(key, payload=req, encoding=MSGPACK, timeout=5.0))
                        if replies and replies[0].ok is not None:
                            rtts.append(time.perf_counter() - t)
                    left = w0 + per_call * (i + 1) - time.monotonic()
                    if left > 0:
                        time.sleep(left)
                left = w0 + window - time.monotonic()
                if left > 0:
                    time.sleep(left)
                wall = time.monotonic() - w0
                cpu = [(cpu_s(p) - c) / wall * 100 for p, c in zip(ps, cpu0, strict=True)]
                with lock:
                    hz = [counts[ns] / wall for ns in names]
                    in_robot_time = [
                        (len(st) - 1) / (st[-1] - st[0]) if len(st) > 1 else 0.0
                        for st in stamps.values()
                    ]
                    speed = [
                        (st[-1] - st[0]) / wall if len(st) > 1 else 0.0 for st in stamps.values()
                    ]
                mem = ps[0].memory_full_info()
                rss, uss = mem.rss / 2**20, mem.uss / 2**20
                for sub in subs:
                    sub.undeclare()
        finally:
            for p in reversed(procs):
                stop(p)
    rtts.sort()
    rate = next(e.rate for e in robots[0].info.endpoints if e.plain_name == "/feedback/joint")
    return {
        "n": n,
        "started_s": started,
        "discover_ms": statistics.median(found) * 1e3,
        "rate": rate,
        "hz_min": min(hz),
        "hz_median": statistics.median(hz),
        "speed_median": statistics.median(speed),
        "robot_hz_min": min(in_robot_time),
        "rtt_ms": statistics.median(rtts) * 1e3 if rtts else float("nan"),
        "rtt_p90_ms": rtts[int(0.9 * (len(rtts) - 1))] * 1e3 if rtts else float("nan"),
        "calls_ok": len(rtts),
        "calls": calls * n,
        "router_cpu": cpu[0],
        "router_rss_mb": rss,
        "router_uss_mb": uss,
        "gateway_cpu": statistics.mean(cpu[1:]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", default="1,2,5,10", help="numbers of gateways, comma-separated")
    ap.add_argument("--window", type=float, default=5.0, help="seconds measured per N")
    ap.add_argument("--calls", type=int, default=20, help="set_property calls per robot")
    ap.add_argument(
        "--router-config", default=None, metavar="FILE", help="rgw router --zenoh-config"
    )
    a = ap.parse_args()
    router_args = ["--zenoh-config", a.router_config] if a.router_config else []
    print(f"load average before: {os.getloadavg()}", flush=True)
    rows = []
    for n in (int(x) for x in a.n.split(",")):
        r = one_n(n, a.window, a.calls, router_args)
        rows.append(r)
        print(json.dumps(r), flush=True)
    print(f"load average after: {os.getloadavg()}")
    print()
    print(
        "| N | discovery (all listed) | joint feedback per robot, wall (min / median) "
        f"| in robot time (min, of {rows[0]['rate']:g} Hz) | robots' clock speed "
        "| set_property round trip (median / p90) | router CPU | router memory (own / RSS) "
        "| CPU per gateway |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['n']} | {r['discover_ms']:.0f} ms | {r['hz_min']:.0f} / {r['hz_median']:.0f} Hz "
            f"| {r['robot_hz_min']:.0f} Hz | {r['speed_median']:.2f} x "
            f"| {r['rtt_ms']:.2f} / {r['rtt_p90_ms']:.2f} ms "
            f"({r['calls_ok']}/{r['calls']}) | {r['router_cpu']:.1f} % | "
            f"{r['router_uss_mb']:.0f} / {r['router_rss_mb']:.0f} MiB | {r['gateway_cpu']:.0f} % |"
        )


if __name__ == "__main__":
    main()
