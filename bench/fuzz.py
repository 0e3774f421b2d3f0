"""The long fuzz: invalid inputs to every command endpoint of ``rgw sim``, through Zenoh.

    python bench/fuzz.py [--inputs 100000] [--seed 0]

The gateway runs as ``rgw sim`` in its own process; this process generates inputs with
the suite's hypothesis strategies (``tests/fuzzing.py``: raw bytes, arbitrary JSON and
MessagePack, valid messages with one field broken or an unknown field added), keeps
those the project's codec refuses, sends each and checks its refusal (one event per
topic command, ``reply_err`` per request, ``accepted: false`` per goal). At the end:
how many were sent per endpoint kind, every wrong answer, whether the robot moved
(joint feedback before and after), and the gateway's RSS and threads.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import msgspec
import numpy as np
import psutil
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench.common import machine
from bench.sim_process import rgw_sim
from tests.fuzzing import Prober, Target, expected, payloads, targets

BATCH = 50


def joints(s: zenoh.Session, n: int = 20) -> np.ndarray:
    seen: list[list[float]] = []
    sub = s.declare_subscriber(
        "feedback/joint_sim",
        lambda x: seen.append(msgspec.msgpack.decode(x.payload.to_bytes())["position"]),
    )
    deadline = time.monotonic() + 10
    while len(seen) < n and time.monotonic() < deadline:
        time.sleep(0.01)
    sub.undeclare()
    return np.array(seen[-1])


def run_target(
    t: Target, per: int, prober: Prober, sent: Counter[str], problems: list[str]
) -> None:
    """``per`` batches of generated inputs for one endpoint; only the invalid ones are
    sent."""

    @settings(
        max_examples=per, deadline=None, database=None, suppress_health_check=list(HealthCheck)
    )
    @given(data=st.data())
    def one(data: st.DataObject) -> None:
        # A batch per example: inputs go out back to back and are checked afterwards.
        batch = data.draw(st.lists(payloads(t.type_), min_size=BATCH, max_size=BATCH))
        invalid = [(p, e) for p, e in batch if expected(t, p, e) is not None]
        sent[t.kind] += len(invalid)
        problems.extend(prober.probe_batch(t, invalid))

    one()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--inputs", type=int, default=130_000)
    a = ap.parse_args()
    with rgw_sim() as (s, proc):
        rss0, th0 = proc.memory_info().rss, proc.num_threads()
        q0 = joints(s)
        prober = Prober(s)
        ts = targets("sim")
        per = max(1, a.inputs // (len(ts) * BATCH))
        sent: Counter[str] = Counter()
        problems: list[str] = []
        t0 = time.perf_counter()
        for i, t in enumerate(ts):
            run_target(t, per, prober, sent, problems)
            done = sum(sent.values())
            el = time.perf_counter() - t0
            print(  # progress, so that a run cut short still says what it did
                f"  [{i + 1}/{len(ts)}] {t.key}: {done} sent in {el:.0f} s, "
                f"{len(problems)} wrong, gateway RSS {proc.memory_info().rss / 2**20:.0f} MiB",
                flush=True,
            )
            if not proc.is_running() or proc.status() == psutil.STATUS_ZOMBIE:
                problems.append("the gateway exited")
                break
        wall = time.perf_counter() - t0
        q1 = joints(s)
        rss1, th1 = proc.memory_info().rss, proc.num_threads()
        total = sum(sent.values())
        print(f"# fuzz: {machine()}")
        print(
            f"- {total} invalid inputs in {wall:.0f} s ({total / wall:.0f}/s) to {len(ts)} "
            f"endpoints: {dict(sent)}"
        )
        print(f"- wrong answers: {len(problems)}" + "".join(f"\n  {p}" for p in problems[:20]))
        print(f"- largest joint change over the run: {np.abs(q1 - q0).max():.2e} rad")
        print(f"- gateway RSS {rss0 / 2**20:.0f} -> {rss1 / 2**20:.0f} MiB, threads {th0} -> {th1}")
        prober.close()


if __name__ == "__main__":
    main()
