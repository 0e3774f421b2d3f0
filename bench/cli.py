"""How fast ``rgw`` answers: start-up, and refusing when no gateway listens.

    .venv/bin/python bench/cli.py --rounds 7

Interleaved per round, each as a fresh process (what a person or a script pays):
``python -c pass`` (the interpreter alone, the baseline), ``rgw list`` (start-up and
the catalog, no network), ``rgw echo --help`` (start-up and the parser alone) and
``rgw info --connect <a free port>`` (start-up, then the
refusal: the TCP probe, exit 6). In this process, the refusal alone: ``main(["info",
...])`` after the imports are warm. Medians of wall time; CPU time of the child too,
since on a shared machine the wall time mostly measures the others' load.
"""

from __future__ import annotations

import argparse
import os
import resource
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def timed(argv: list[str]) -> tuple[float, float, int]:
    """Wall seconds, child CPU seconds, exit status."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, env={**os.environ})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.returncode


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    py = sys.executable
    cases = {
        "python -c pass": [py, "-c", "pass"],
        "rgw list": [py, "-m", "cli.main", "list"],
        "rgw echo --help": [py, "-m", "cli.main", "echo", "--help"],
        "rgw info, nothing listening": [
            py, "-m", "cli.main", "info", "--connect", f"127.0.0.1:{free_port()}",
        ],
    }  # fmt: skip
    walls: dict[str, list[float]] = {k: [] for k in cases}
    cpus: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.rounds):
        for name, argv in cases.items():
            wall, cpu, code = timed(argv)
            if name.startswith("rgw info") and code != 6:
                raise SystemExit(f"expected exit 6 (no gateway), got {code}")
            walls[name].append(wall)
            cpus[name].append(cpu)
    sys.path.insert(0, str(ROOT))
    from cli.main import main as rgw

    refusals = []
    dead = f"127.0.0.1:{free_port()}"
    rgw(["info", "--connect", dead])  # warm the imports
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        rgw(["info", "--connect", dead])
        refusals.append(time.perf_counter() - t0)
    print(f"{args.rounds} rounds, interleaved; medians")
    for name in cases:
        print(
            f"- {name}: wall median {statistics.median(walls[name]) * 1e3:.0f} ms, "
            f"CPU median {statistics.median(cpus[name]) * 1e3:.0f} ms"
        )
    print(f"- the refusal alone, in process: median {statistics.median(refusals) * 1e6:.0f} us")


if __name__ == "__main__":
    main()
