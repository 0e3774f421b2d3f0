"""Publish-to-callback latency and throughput: the gateway's transport layer against raw
zenoh-python, in the same run, over loopback (goal: median latency overhead <= 20 %).

    python bench/transport.py [--messages 3000] [--rounds 5]

Both sides use two sessions (a listening peer and a client) in one process, so one clock
stamps the put and the callback. Raw zenoh puts pre-encoded bytes and its callback does
not decode; the gateway layer encodes a JointState with ``Publisher.put`` and decodes it
in ``Node.subscribe`` before the callback. Latency is measured at 1 kHz (no queueing);
throughput as fast as the publisher can go. Rounds alternate raw and gateway so drift on
a noisy machine hits both alike; the figures are medians over rounds.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import zenoh

from bench.common import joint_state, machine
from gateway.transport import CODEC, Node
from gateway.transport.node import QOS
from schemas import JointState


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def sessions() -> tuple[Node, Node]:
    loc = f"tcp/127.0.0.1:{free_port()}"
    pub = Node.open(listen=[loc])
    sub = Node.open(mode="client", connect=[loc])
    return pub, sub


def run_round(kind: str, n: int, paced: bool) -> tuple[list[float], float]:
    pub_node, sub_node = sessions()
    stamps: dict[int, float] = {}
    lat: list[float] = []
    got = threading.Event()
    count = [0]
    msg = joint_state()
    last = [0.0]

    def record(t: float) -> None:
        if paced:
            lat.append(t - stamps[count[0]])
        count[0] += 1
        last[0] = t
        if count[0] == n:
            got.set()

    try:
        if kind == "raw":
            payload = CODEC.encode(msg)

            def on_raw(sample: zenoh.Sample) -> None:
                record(time.perf_counter())

            sub_node.session.declare_subscriber("bench/joint", on_raw)
            p = pub_node.session.declare_publisher(
                "bench/joint", encoding=zenoh.Encoding("application/msgpack"), **QOS["command"]
            )

            def put() -> None:
                p.put(payload)
        else:

            def on_msg(m: JointState) -> None:
                record(time.perf_counter())

            sub_node.subscribe("/bench/joint", JointState, on_msg)
            gp = pub_node.publisher("/bench/joint", "command")

            def put() -> None:
                gp.put(msg)

        time.sleep(0.5)  # let the subscription propagate before counting
        t0 = time.perf_counter()
        for i in range(n):
            if paced:
                # sleep, not spin: a spinning loop would hold the GIL from the callbacks
                time.sleep(max(0.0, t0 + i * 1e-3 - time.perf_counter()))
                stamps[i] = time.perf_counter()
            put()
        got.wait(30)
        return lat, count[0] / (last[0] - t0)
    finally:
        sub_node.close()
        pub_node.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--messages", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    med: dict[str, list[float]] = {"raw": [], "gateway": []}
    p99: dict[str, list[float]] = {"raw": [], "gateway": []}
    thr: dict[str, list[float]] = {"raw": [], "gateway": []}
    for _ in range(a.rounds):
        for kind in ("raw", "gateway"):
            lat, _ = run_round(kind, a.messages, paced=True)
            lat.sort()
            med[kind].append(statistics.median(lat) * 1e6)
            p99[kind].append(lat[int(0.99 * len(lat))] * 1e6)
            _, rate = run_round(kind, a.messages * 3, paced=False)
            thr[kind].append(rate)
    print(f"# transport: {machine()}; reliable, blocking, express publishers on both paths")
    print(
        f"# {a.rounds} rounds x {a.messages} JointState messages at 1 kHz; throughput "
        f"with {a.messages * 3} back to back"
    )
    print("| path | median latency us | p99 latency us | throughput msg/s |")
    print("|---|---|---|---|")
    for kind in ("raw", "gateway"):
        print(
            f"| {'raw zenoh-python' if kind == 'raw' else 'gateway transport'} | "
            f"{statistics.median(med[kind]):.1f} | {statistics.median(p99[kind]):.1f} | "
            f"{statistics.median(thr[kind]):.0f} |"
        )
    ratios = [g / r for g, r in zip(med["gateway"], med["raw"], strict=True)]
    print(
        f"\nmedian latency overhead: {100 * (statistics.median(ratios) - 1):+.1f} % "
        f"(median of per-round ratios {', '.join(f'{x:.2f}' for x in ratios)})"
    )


if __name__ == "__main__":
    main()
