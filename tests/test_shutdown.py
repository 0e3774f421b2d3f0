"""A Ctrl-C at any moment of the start-up stops ``rgw sim`` and its children within 5 s.

A terminal's Ctrl-C is a SIGINT to the process group: before, one sent within a second
of ``_gateway/info`` answering killed the estimators' process in the middle of its
imports and left the gateway running 30 s later. Here a few moments of the start-up
(the full grid of delays, 5 times each, is ``bench/shutdown.py``; docs/performance.md)."""

from __future__ import annotations

import pytest

from bench.shutdown import LIMIT_S, one


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("delay", [0.0, 0.3, 1.0])
def test_a_group_sigint_during_the_start_up_stops_everything_within_5_s(delay: float) -> None:
    o = one(delay, "--no-cameras")
    assert not o.stragglers, f"left running: {o.stragglers}\n{o.log}"
    assert o.exit_s < LIMIT_S, f"{o.exit_s:.2f} s\n{o.log}"
    assert "Traceback" not in o.log, o.log


#: ``rgw`` with an object that takes 20 s to destroy when the interpreter tears its modules
#: down: what a loaded machine made of the real teardown (Zenoh's threads joined, MuJoCo,
#: numpy), past 5 s at load 20-25, where the grace timer (a daemon thread) no longer runs
SLOW_TEARDOWN = (
    "-c",
    "import sys, time\n"
    "class SlowTeardown:\n"
    "    def __del__(self):\n"
    "        time.sleep(20)\n"
    "keep = SlowTeardown()\n"
    "from cli.main import main\n"
    "sys.exit(main(sys.argv[1:]))\n",
)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_slow_interpreter_exit_is_cut_at_the_grace() -> None:
    """Closed within a second, the gateway then exited only once the interpreter's
    teardown was done (exit code 0 after 6.5 s in the grid at load 25; 20 s here): the
    kernel's SIGALRM now ends it at the grace, children gone first."""
    o = one(1.0, "--no-cameras", launcher=SLOW_TEARDOWN)
    assert not o.stragglers, f"left running: {o.stragglers}\n{o.log}"
    assert o.exit_s < LIMIT_S, f"{o.exit_s:.2f} s\n{o.log}"
    assert "Traceback" not in o.log, o.log


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_sigint_while_the_cameras_start_ends_cleanly() -> None:
    """A SIGINT as the cameras' renderer starts (3-4 s of imports on a busy machine,
    during which it reads nothing): the gateway ends it at once and exits 0, where it
    waited for it and was cut short by its grace (its shared memory left behind)."""
    o = one(0.0, after_child="backends.sim.cameras.process")
    assert not o.stragglers, f"left running: {o.stragglers}\n{o.log}"
    assert o.code == 0 and "not stopped" not in o.log, o.log
    assert o.exit_s < LIMIT_S, f"{o.exit_s:.2f} s\n{o.log}"
    assert "Traceback" not in o.log and "leaked" not in o.log, o.log


@pytest.mark.slow
def test_an_estimators_process_that_dies_while_starting_is_reported_at_once() -> None:
    """Killed in the middle of its imports, the child is reported as such within
    seconds (it was waited for 60 s before), and the error names its exit code."""
    import os
    import signal
    import threading
    import time

    import psutil

    from backends.navstack.worker import EngineError, EngineProcess

    box: list[BaseException] = []

    def start() -> None:
        try:
            EngineProcess(lambda *_: None, lambda *_: None, start_timeout=60.0).close()
        except BaseException as e:
            box.append(e)

    t = threading.Thread(target=start)
    t0 = time.monotonic()
    t.start()
    me = psutil.Process()
    child = None

    def worker(c: psutil.Process) -> bool:
        try:
            return "backends.navstack.worker" in " ".join(c.cmdline())
        except psutil.Error:  # another test's child of this process, gone or a zombie
            return False

    while child is None and time.monotonic() - t0 < 30:
        child = next((c for c in me.children() if worker(c)), None)
        time.sleep(0.005)
    assert child is not None
    os.kill(child.pid, signal.SIGKILL)  # the child this test's EngineProcess started
    t.join(timeout=20)
    assert not t.is_alive()
    assert box and isinstance(box[0], EngineError), box
    assert "exited with code -9 while starting" in str(box[0])
    assert time.monotonic() - t0 < 30
