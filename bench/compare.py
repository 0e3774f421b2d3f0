"""Run a benchmark on two checkouts, interleaved, and compare the figures.

    python bench/compare.py --base /tmp/base --new . --rounds 3 bench/control.py --seconds 8

Each round runs the script of each checkout (its own ``bench/...``, with ``PYTHONPATH``
at that checkout), base first, then new, so a load that comes and goes on the machine
falls on both. Every figure a run prints as ``median N us``, ``p99 N us`` or ``N.Nx``
(real-time factors) is collected per line; the table gives the median over the rounds
of each, new / base of those medians (for times, above 1 is slower; for real-time
factors, below 1), and the median and range of the per-round ratios (each new run over
the base run just before it), which a load shared by both runs of a round cancels out of.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

FIGURE = re.compile(r"(median|p99)\s+([\d.]+)\s*us|([\d.]+)x\b")


def figures(out: str) -> dict[str, float]:
    """``line label / kind #k`` -> value, for every figure of every ``- `` line."""
    found: dict[str, float] = {}
    for line in out.splitlines():
        if not line.startswith("- "):
            continue
        label = line[2:].split(":")[0].strip()
        for k, m in enumerate(FIGURE.finditer(line)):
            if m.group(1):
                found[f"{label} / {m.group(1)} us #{k}"] = float(m.group(2))
            else:
                found[f"{label} / rtf x #{k}"] = float(m.group(3))
    return found


def run(tree: Path, script: Path, args: list[str]) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    r = subprocess.run(
        [sys.executable, str(script), *args],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    if r.returncode != 0:
        raise SystemExit(f"{script} on {tree} failed:\n{r.stdout}\n{r.stderr}")
    print(r.stdout, end="", flush=True)
    return figures(r.stdout)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", type=Path, required=True, help="the baseline checkout")
    ap.add_argument("--new", type=Path, default=Path("."), help="the checkout to compare")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument(
        "--same-script",
        action="store_true",
        help="run the new checkout's script on both (one that only imports the project)",
    )
    ap.add_argument("script", help="the benchmark, relative to each checkout")
    ap.add_argument("args", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    if a.rounds < 1:
        raise SystemExit("--rounds must be >= 1")
    runs: dict[str, list[dict[str, float]]] = {"base": [], "new": []}
    for k in range(a.rounds):
        for which, tree in (("base", a.base), ("new", a.new)):
            print(f"## round {k + 1}, {which} ({tree.resolve()})", flush=True)
            script = (a.new if a.same_script else tree).resolve() / a.script
            runs[which].append(run(tree.resolve(), script, a.args))
    keys = [k for k in runs["base"][0] if all(k in r for r in runs["base"] + runs["new"])]
    print(
        f"\n| figure | base (median of {a.rounds}) | new | new / base "
        "| per-round ratio: median [min, max] |"
    )
    print("|---|---|---|---|---|")
    for key in keys:
        b = statistics.median(r[key] for r in runs["base"])
        n = statistics.median(r[key] for r in runs["new"])
        ratios = [
            rn[key] / rb[key] for rb, rn in zip(runs["base"], runs["new"], strict=True) if rb[key]
        ]
        spread = (
            f"{statistics.median(ratios):.2f} [{min(ratios):.2f}, {max(ratios):.2f}]"
            if ratios
            else "-"
        )
        print(f"| {key} | {b:.1f} | {n:.1f} | {n / b:.2f} | {spread} |")


if __name__ == "__main__":
    main()
