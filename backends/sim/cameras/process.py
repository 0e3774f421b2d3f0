"""The renderer process: ``python -m backends.sim.cameras.process`` (started by SimCameras).

It reads its settings (:class:`Settings`, MessagePack) on stdin, builds its own copy of
the simulation's model with the rig's cameras, opens an offscreen OpenGL context and a
Zenoh session of its own (client of the gateway, with the gateway's namespace, encoding
and Zenoh configuration), declares a publisher per camera topic and answers on stdout
``ready {"shm": N}`` (N: the bytes of its shared-memory pool for images, 0 for plain
bytes) or ``error MESSAGE``. Then, while a topic of a camera has a subscriber (Zenoh's
matching status), it renders that camera at its rate in simulated time from the state
the simulation hands it (:class:`~.feed.StateFeed`), and publishes. While nothing
subscribes it sleeps. It exits when its stdin closes (the gateway stopped or
died).

It runs at a lower CPU priority (nice 10) than the gateway, whose 1 kHz loop must never
wait for a frame.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading
from types import FrameType

import msgspec

from .settings import Settings

log = logging.getLogger("robot_gateway.cameras")


def _answer(line: str) -> None:
    sys.stdout.write(line.replace("\n", " ") + "\n")
    sys.stdout.flush()


def _on_sigterm(_signum: int, _frame: FrameType | None) -> None:
    # the gateway's stop while this still starts (SimCameras.stop): unwind through the
    # finally blocks, so that a pool already made is released
    raise SystemExit(0)


def main() -> int:
    signal.signal(signal.SIGTERM, _on_sigterm)
    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s rgw-cameras: %(message)s"
    )
    try:
        size = int(sys.stdin.buffer.readline())
        settings = msgspec.msgpack.decode(sys.stdin.buffer.read(size), type=Settings)
    except Exception as e:
        _answer(f"error cannot read the renderer's settings: {e}")
        return 2
    if settings.nice:
        os.nice(settings.nice)
    try:
        from .publish import CameraServer

        server = CameraServer(settings)
    except Exception as e:
        _answer(f"error {e}")
        return 1
    stop = threading.Event()

    def watch_stdin() -> None:
        sys.stdin.buffer.read()  # returns at EOF: the gateway closed the pipe or died
        stop.set()
        server.wake()

    threading.Thread(target=watch_stdin, name="stdin-eof", daemon=True).start()
    _answer("ready " + json.dumps({"shm": server.shm.size if server.shm else 0}))
    try:
        server.run(stop)
    finally:
        server.close()
    return 0


if __name__ == "__main__":
    code = main()
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    # everything it holds is released (the pool, the session, the GL context): the
    # interpreter's own teardown (MuJoCo, Zenoh, numpy) took 1-2 s more at nice 10 on a
    # busy machine, which a stopping gateway waited out
    os._exit(code)
