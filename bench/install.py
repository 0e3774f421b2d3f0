"""The base install against the full one: size on disk and ``import gateway.client``.

    .venv/bin/python bench/install.py [--python python3.12] [--rounds 7]

Makes a fresh venv with ``pip install .`` (no extras: the client) in a temporary folder
and compares it with this venv (the full ``[test]`` install, every extra): the size of
each venv's site-packages (what the install put there, pip and setuptools not counted)
and the median CPU time of ``python -c "import gateway.client"`` in each, interleaved,
``python -c pass`` of each as the baseline. ``--python`` picks the fresh venv's
interpreter (default: this one's).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: what a fresh venv has before anything is installed (not the install's)
SEED = ("pip", "setuptools", "_distutils_hack", "distutils-precedence.pth")


def size(site: Path) -> int:
    total = 0
    for entry in site.iterdir():
        if entry.name.split("-")[0] in SEED or entry.name in SEED:
            continue
        if entry.name.startswith("__editable__"):
            continue
        paths = [entry] if entry.is_file() else [p for p in entry.rglob("*") if p.is_file()]
        total += sum(p.lstat().st_size for p in paths)
    return total


def cpu(argv: list[str]) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(argv, check=True, capture_output=True, cwd=tempfile.gettempdir())
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--python", default=sys.executable)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="rgw-bench-install-") as tmp:
        src = Path(tmp) / "src"
        shutil.copytree(
            ROOT, src, ignore=shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.egg-info")
        )
        venv = Path(tmp) / "venv"
        subprocess.run([args.python, "-m", "venv", str(venv)], check=True)
        py = str(venv / "bin" / "python")
        subprocess.run([py, "-m", "pip", "install", "-q", str(src)], check=True, env=os.environ)
        base_site = Path(
            subprocess.run(
                [py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                check=True, capture_output=True, text=True,
            ).stdout.strip()
        )  # fmt: skip
        full_site = Path(sysconfig.get_paths()["purelib"])
        base, full = size(base_site), size(full_site)
        cases = {
            "base: python -c pass": [py, "-c", "pass"],
            "base: import gateway.client": [py, "-c", "import gateway.client"],
            "full: python -c pass": [sys.executable, "-c", "pass"],
            "full: import gateway.client": [sys.executable, "-c", "import gateway.client"],
        }
        times: dict[str, list[float]] = {k: [] for k in cases}
        for _ in range(args.rounds):
            for name, argv in cases.items():
                times[name].append(cpu(argv))
        version = subprocess.run(
            [py, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
            check=True, capture_output=True, text=True,
        ).stdout.strip()  # fmt: skip
    print(
        f"base install (Python {version}, no extras) against this venv (full), "
        f"load {os.getloadavg()[0]:.1f}"
    )
    print(
        f"- site-packages: base {base / 1e6:.0f} MB, full {full / 1e6:.0f} MB "
        f"({base / full:.2f} of it)"
    )
    for name, t in times.items():
        print(f"- {name}: CPU median {statistics.median(t) * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
