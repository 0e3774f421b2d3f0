"""Run ``rgw`` under a memory watch, to find what grows in a long run (``bench/soak.py
--memtrace FILE``).

    python bench/memtrace.py FILE [--interval 60] [--warmup 300] [--trim] \
        [--tracemalloc FRAMES] -- sim --listen ... --state-dir ...

Every ``--interval`` seconds a line goes to ``FILE``: the process's RSS, the blocks
Python's allocator holds (``sys.getallocatedblocks``) and the objects the garbage
collector tracks; with ``--trim``, RSS again after glibc's ``malloc_trim(0)`` (memory
freed but kept by the allocator goes back: what it takes away is fragmentation, not a
leak). After ``--warmup`` seconds a baseline is taken; from then on each line is
followed by the object types whose count grew most since then. These cost little (a
``gc.get_objects()`` a minute). ``--tracemalloc N`` also traces every allocation
(``N`` frames; slow: the simulation runs well below real time) and lists the sites that
grew most. RSS growing while the Python figures are flat means the growth is native
(Zenoh, MuJoCo, the allocator), not Python objects.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import gc
import os
import runpy
import sys
import threading
import time
import tracemalloc
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    return ctypes.CDLL(name) if name else None


def type_counts() -> Counter[str]:
    return Counter(type(o).__qualname__ for o in gc.get_objects())


def watch(out: Path, interval: float, warmup: float, trim: bool) -> None:
    libc = _libc() if trim else None
    t0 = time.monotonic()
    base: Counter[str] | None = None
    snap0: tracemalloc.Snapshot | None = None
    # what this module itself allocates (snapshots, lines) is not the gateway's
    ignore = [
        tracemalloc.Filter(False, tracemalloc.__file__),
        tracemalloc.Filter(False, __file__),
    ]
    with open(out, "w", buffering=1) as f:
        while True:
            time.sleep(interval)
            minute = (time.monotonic() - t0) / 60
            counts = type_counts()
            line = (
                f"{minute:6.1f} min: RSS {rss_mib():.1f} MiB, "
                f"blocks {sys.getallocatedblocks()}, gc objects {counts.total()}"
            )
            if tracemalloc.is_tracing():
                line += f", traced {tracemalloc.get_traced_memory()[0] / 2**20:.2f} MiB"
            if libc is not None:
                libc.malloc_trim(0)
                line += f", RSS after malloc_trim {rss_mib():.1f} MiB"
            f.write(line + "\n")
            if minute * 60 < warmup:
                continue
            if base is None:
                base = counts
                f.write("  baseline taken\n")
            else:
                grew = sorted(((counts[k] - base[k], k) for k in counts), reverse=True)[:12]
                f.write("  object types grown since the baseline: ")
                f.write(", ".join(f"{k} {d:+d} ({counts[k]})" for d, k in grew if d) + "\n")
            del counts
            if not tracemalloc.is_tracing():
                continue
            snap = tracemalloc.take_snapshot().filter_traces(ignore)
            if snap0 is None:
                snap0 = snap
                continue
            by_line = snap.compare_to(snap0, "lineno")
            f.write(
                f"  traced since the baseline: {sum(s.size_diff for s in by_line) / 2**10:+.0f}"
            )
            f.write(" KiB; top sites:\n")
            for st in by_line[:15]:
                f.write(f"    {st.size_diff / 2**10:+9.1f} KiB {st.count_diff:+7d} blocks  {st}\n")
            for st in snap.compare_to(snap0, "traceback")[:3]:
                f.write(f"    {st.size_diff / 2**10:+9.1f} KiB {st.count_diff:+7d} blocks from:\n")
                for frame in st.traceback.format()[-16:]:
                    f.write(f"        {frame}\n")
            del snap, by_line


def main() -> None:
    argv = sys.argv[1:]
    if "--" not in argv:
        raise SystemExit("usage: memtrace.py FILE [options] -- RGW-ARGS...")
    split = argv.index("--")
    ap = argparse.ArgumentParser()
    ap.add_argument("file", type=Path)
    ap.add_argument("--interval", type=float, default=60.0)
    ap.add_argument("--warmup", type=float, default=300.0)
    ap.add_argument("--tracemalloc", type=int, default=0, metavar="FRAMES")
    ap.add_argument("--trim", action="store_true")
    a = ap.parse_args(argv[:split])
    if a.tracemalloc:
        tracemalloc.start(a.tracemalloc)
    threading.Thread(
        target=watch, args=(a.file, a.interval, a.warmup, a.trim), daemon=True, name="memtrace"
    ).start()
    sys.path.insert(0, str(ROOT))
    sys.argv = ["rgw", *argv[split + 1 :]]
    runpy.run_module("cli.main", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
