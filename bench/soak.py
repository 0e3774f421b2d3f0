"""Soak: ``rgw sim`` under mixed load for a long time; RSS and threads per minute.

    python bench/soak.py [--minutes 30] [--interval 60] [--memtrace FILE [--trim] [--tracemalloc N]]

The gateway runs as ``rgw sim`` in its own process. This process, over loopback Zenoh,
at once: follows joint feedback and server state, sends torso MoveJoint goals back and
forth and waits for each result, calls ``set_property`` (SpeedRatio) and
``_gateway/info`` twice a second, streams joint_position targets at 50 Hz, and sends
invalid commands and requests at 100 Hz (each refused). Every ``--interval`` seconds it
prints the gateway's RSS, threads and open files, and what the load did. Goal: flat
after warm-up. ``--memtrace FILE`` runs the gateway under ``bench/memtrace.py``
(tracemalloc: what Python allocation sites grow, written to FILE each interval; slower).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
import uuid
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import msgspec
import psutil
import zenoh

from bench.common import machine
from bench.sim_process import rgw_sim

MP = zenoh.Encoding("application/msgpack")
JSON = zenoh.Encoding("application/json")


def alive(proc: psutil.Process) -> bool:
    return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE


def ask(s: zenoh.Session, key: str, obj: object | None, timeout: float = 5.0) -> object:
    payload = msgspec.msgpack.encode(obj) if obj is not None else None
    for r in s.get(key, payload=payload, encoding=MP if payload else None, timeout=timeout):
        if r.ok is not None:
            return msgspec.msgpack.decode(r.ok.payload.to_bytes())
        return None
    return None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--interval", type=float, default=60.0)
    ap.add_argument("--memtrace", type=Path, help="tracemalloc report of the gateway")
    ap.add_argument("--warmup", type=float, default=300.0, help="--memtrace's baseline, s")
    ap.add_argument("--trim", action="store_true", help="--memtrace: malloc_trim each line")
    ap.add_argument("--tracemalloc", type=int, default=0, help="--memtrace: frames (slow)")
    a = ap.parse_args()
    wrap = None
    if a.memtrace is not None:
        script = Path(__file__).resolve().parent / "memtrace.py"
        wrap = [str(script), str(a.memtrace.resolve()), "--interval", str(a.interval)]
        wrap += ["--warmup", str(a.warmup), "--tracemalloc", str(a.tracemalloc)]
        wrap += ["--trim"] if a.trim else []
    stop = threading.Event()
    counts: Counter[str] = Counter()
    with rgw_sim(wrap=wrap) as (s, proc):
        codes: Counter[str] = Counter()

        def on_event(sample: zenoh.Sample) -> None:
            # which refusals the gateway reported: source and code, so a valid command's
            # event (there should be none) stands out from the invalid load's
            try:
                ev = msgspec.msgpack.decode(sample.payload.to_bytes())
                codes[f"{ev.get('source')}:{ev.get('code')}"] += 1
            except (msgspec.DecodeError, AttributeError):
                codes["undecodable"] += 1
            counts["_gateway/events"] += 1

        subs = [
            s.declare_subscriber(k, lambda _x, k=k: counts.update([k]))
            for k in ("feedback/joint_sim", "feedback/robot_server_state_sim")
        ]
        subs.append(s.declare_subscriber("_gateway/events", on_event))

        def motions() -> None:
            targets = ([0.05, 0.05, 0.0], [0.0, 0.0, 0.0])
            k = 0
            while not stop.is_set():
                gid = uuid.uuid4().hex
                goal = {"type": "MoveJoint", "motion_group": "Torso", "target": targets[k % 2]}
                rep = ask(
                    s, "control/move_robot_sim/_action/send_goal", {"goal_id": gid, "goal": goal}
                )
                if isinstance(rep, dict) and rep.get("accepted"):
                    res = ask(s, "control/move_robot_sim/_action/get_result", {"goal_id": gid}, 60)
                    counts[
                        "goals ok"
                        if isinstance(res, dict) and res.get("status") == 4
                        else "goals not ok"
                    ] += 1
                k += 1

        def calls() -> None:
            while not stop.wait(0.5):
                ask(s, "control/set_property_sim", {"property_type": "SpeedRatio", "value": "1.0"})
                ask(s, "_gateway/info", None)
                counts["calls"] += 2

        def commands() -> None:
            pub = s.declare_publisher("control/joint_position_sim", encoding=MP)
            cmd = msgspec.msgpack.encode({"name": ["NECK1"], "position": [0.0]})
            while not stop.wait(0.02):
                pub.put(cmd)
                counts["commands"] += 1

        def invalid() -> None:
            while not stop.wait(0.01):
                s.put("control/joint_position_sim", b'{"name": ["NOPE"]}', encoding=JSON)
                ask(s, "control/set_property_sim", {"property_type": "Nope"})
                counts["invalid"] += 2

        threads = [
            threading.Thread(target=f, daemon=True) for f in (motions, calls, commands, invalid)
        ]
        for t in threads:
            t.start()
        print(f"# soak: {machine()}; {a.minutes:g} min, a line every {a.interval:g} s", flush=True)
        t0 = time.monotonic()
        last: Counter[str] = Counter()
        while time.monotonic() - t0 < a.minutes * 60 and alive(proc):
            time.sleep(min(a.interval, a.minutes * 60 - (time.monotonic() - t0)))
            now = Counter(counts)
            delta = {k: now[k] - last[k] for k in sorted(now)}
            last = now
            print(
                f"- {(time.monotonic() - t0) / 60:5.1f} min: "
                f"RSS {proc.memory_info().rss / 2**20:.0f} MiB, "
                f"threads {proc.num_threads()}, open files {len(proc.open_files())}; {delta}",
                flush=True,
            )
            print(f"  events by source:code so far: {dict(codes)}", flush=True)
        stop.set()
        for t in threads:
            t.join(timeout=70)
        for sub in subs:
            sub.undeclare()
        lasted = alive(proc)
    print(f"- the gateway {'ran to the end' if lasted else 'EXITED EARLY'}", flush=True)


if __name__ == "__main__":
    main()
