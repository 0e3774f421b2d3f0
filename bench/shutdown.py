"""Ctrl-C at any moment of the start-up: ``rgw sim`` (and its children) gone within 5 s.

Starts ``rgw sim`` in a process group of its own, waits until ``_gateway/info``
answers, waits ``delay`` more seconds and sends SIGINT to that group (what a terminal's
Ctrl-C does), then measures how long until the gateway's process and every process it
started have exited. The grid: each delay in ``--delays`` ``--repeat`` times. Each run
also notes the exit code and the shared-memory files (``/dev/shm``) the gateway and its
children had mapped at the signal, and reports those still there after the exit.

    .venv/bin/python bench/shutdown.py                      # 0 0.1 0.3 0.5 1 2 s, 5 times
    .venv/bin/python bench/shutdown.py --delays 0 1 --repeat 2
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import psutil
import zenoh

ROOT = Path(__file__).resolve().parents[1]
LIMIT_S = 5.0


@dataclass
class Outcome:
    delay: float
    exit_s: float  # from the signal until the gateway and all its children were gone
    code: int | None
    stragglers: list[int]  # pids still alive at the limit (killed by the bench)
    log: str
    shm_left: list[str] = field(default_factory=list)  # mapped at the signal, there after


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def info_answers(session: zenoh.Session) -> bool:
    return any(r.ok is not None for r in session.get("_gateway/info", timeout=0.5))


def one(
    delay: float,
    *extra: str,
    start_timeout: float = 120.0,
    after_child: str = "",
    launcher: tuple[str, ...] = ("-m", "cli.main"),
) -> Outcome:
    """One start, one group SIGINT ``delay`` s after info answers (and, with
    ``after_child``, after a child whose command line holds it has appeared).
    ``launcher``: what runs ``rgw`` (``-c`` and a program that calls ``cli.main.main``)."""
    port = free_port()
    with tempfile.TemporaryDirectory() as state:
        log_path = Path(state) / "gateway.log"
        with log_path.open("w") as log:
            proc = subprocess.Popen(
                [
                    sys.executable,
                    *launcher,
                    "sim",
                    "--listen",
                    f"tcp/127.0.0.1:{port}",
                    "--state-dir",
                    state,
                    *extra,
                ],
                cwd=ROOT,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # its own group: the Ctrl-C goes to it alone
            )
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        seen: set[int] = set()
        try:
            deadline = time.monotonic() + start_timeout
            session = None
            while session is None:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"rgw sim did not start: {log_path.read_text()[-2000:]}")
                try:
                    session = zenoh.open(conf)
                except zenoh.ZError:
                    time.sleep(0.1)
            try:
                while not info_answers(session):
                    if proc.poll() is not None or time.monotonic() > deadline:
                        raise RuntimeError(f"no info: {log_path.read_text()[-2000:]}")
            finally:
                session.close()
            me = psutil.Process(proc.pid)
            while after_child and not any(after_child in _cmdline(c) for c in me.children()):
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"no {after_child}: {log_path.read_text()[-2000:]}")
                time.sleep(0.005)
            t_sig = time.monotonic() + delay
            while time.monotonic() < t_sig:  # note the children as they appear
                seen.update(c.pid for c in me.children(recursive=True))
                time.sleep(0.01)
            seen.update(c.pid for c in me.children(recursive=True))
            shm = _shm_mapped([proc.pid, *seen])
            names = {p: _name(p) for p in seen}
            os.killpg(proc.pid, signal.SIGINT)  # the group this bench started
            t0, wall0 = time.monotonic(), time.time()
            code = None
            gone: dict[str, float] = {}  # the gateway and each child: when it had exited
            while time.monotonic() - t0 < LIMIT_S + 5:
                code = proc.poll()
                if code is not None:
                    gone.setdefault("rgw sim", time.monotonic() - t0)
                alive = [p for p in seen if psutil.pid_exists(p) and _running(p)]
                for p in set(seen) - set(alive):
                    gone.setdefault(f"{names[p]} ({p})", time.monotonic() - t0)
                if code is not None and not alive:
                    break
                time.sleep(0.01)
            exit_s = time.monotonic() - t0
            stragglers = [p for p in seen if psutil.pid_exists(p) and _running(p)]
            if proc.poll() is None:
                stragglers.append(proc.pid)
            left = sorted(p for p in shm if Path(p).exists())
            log_text = log_path.read_text()[-3000:]
            order = sorted(gone.items(), key=lambda x: x[1])
            exits = ", ".join(f"{k} {v:.2f} s" for k, v in order)
            signalled = time.strftime("%H:%M:%S", time.localtime(wall0)) + f"{wall0 % 1:.3f}"[1:]
            log_text = f"SIGINT at {signalled}; exits: {exits}\n{log_text}"
            return Outcome(delay, exit_s, proc.poll(), stragglers, log_text, left)
        finally:
            for pid in [*seen, proc.pid]:  # only what this run started
                if psutil.pid_exists(pid) and _running(pid):
                    os.kill(pid, signal.SIGKILL)
            proc.wait(timeout=10)


def _shm_mapped(pids: list[int]) -> set[str]:
    """The ``/dev/shm`` files that these processes have mapped."""
    out: set[str] = set()
    for pid in pids:
        try:
            maps = Path(f"/proc/{pid}/maps").read_text()
        except OSError:  # gone already
            continue
        for line in maps.splitlines():
            path = line.split(maxsplit=5)[-1] if line.count(" ") >= 5 else ""
            if path.startswith("/dev/shm/"):
                out.add(path.removesuffix(" (deleted)"))
    return out


def _name(pid: int) -> str:
    """A child's module or program, for the report: ``backends.navstack.worker``."""
    try:
        argv = psutil.Process(pid).cmdline()
    except psutil.Error:
        return "?"
    if "-m" in argv[:-1]:
        return argv[argv.index("-m") + 1]
    return Path(argv[0]).name if argv else "?"


def _cmdline(p: psutil.Process) -> str:
    try:
        return " ".join(p.cmdline())
    except psutil.Error:  # gone, or a zombie
        return ""


def _running(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--delays", type=float, nargs="+", default=[0, 0.1, 0.3, 0.5, 1, 2])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--verbose", action="store_true", help="every run's exits and log")
    ap.add_argument("extra", nargs="*", help="more rgw sim arguments (after --)")
    a = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}; limit {LIMIT_S} s")
    worst = 0.0
    failures = 0
    for d in a.delays:
        times, codes, shm_left = [], [], 0
        for _ in range(a.repeat):
            o = one(d, *a.extra)
            times.append(o.exit_s)
            codes.append(o.code)
            shm_left += len(o.shm_left)
            worst = max(worst, o.exit_s)
            failed = o.exit_s > LIMIT_S or bool(o.stragglers or o.shm_left) or o.code != 0
            failures += failed
            if failed or a.verbose:
                print(
                    f"  delay {d}: {o.exit_s:.2f} s, code {o.code}, stragglers {o.stragglers},"
                    f" shared memory left {o.shm_left}\n{o.log}"
                )
        print(
            f"delay {d:4.1f} s: exit {min(times):.2f} .. {max(times):.2f} s over {a.repeat};"
            f" codes {codes}; shared memory files left {shm_left}; load"
            f" {os.getloadavg()[0]:.1f}",
            flush=True,
        )
    print(
        f"worst {worst:.2f} s; {failures} runs over {LIMIT_S} s, with a child or shared"
        " memory left, or not exit code 0"
    )
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
