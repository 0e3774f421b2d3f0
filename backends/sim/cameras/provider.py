"""The simulated robot's cameras, seen from the gateway: a renderer process and its feed.

:class:`SimCameras` starts ``python -m backends.sim.cameras.process`` with the model's
MJCF, the rig and the gateway's Zenoh settings, and answers the renderer's requests for
state from the simulation's loop (:meth:`serve`, a compare per cycle while nobody
watches). The renderer publishes on Zenoh itself, so no image ever passes through the
gateway's interpreter, and a render never holds the GIL the 1 kHz loop needs.

The renderer connects as a Zenoh client to where the gateway listens (a wildcard
address becomes the loopback), with the gateway's configuration file if it has one
(TLS, credentials), or else to the gateway's own ``connect`` endpoints.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import subprocess
import sys
import threading
from collections.abc import Sequence
from typing import IO, Any

import msgspec
import mujoco

from gateway import children
from gateway.robot.cameras import TOPICS, Rig

from .feed import StateFeed
from .settings import Session, Settings

log = logging.getLogger("robot_gateway.cameras")

_WILDCARD = re.compile(
    r"^(?P<proto>[a-z0-9-]+)/(?P<host>0\.0\.0\.0|\[::\]|\[0*:*0*\])(?P<rest>:.*)$"
)
_STARTUP_TIMEOUT = 60.0  # s: import, model compile and GL set-up on a busy machine


class CamerasUnavailable(RuntimeError):
    """The renderer could not start (no OpenGL, no reachable session, ...)."""


def renderer_endpoints(listen: Sequence[str], connect: Sequence[str]) -> list[str]:
    """Where the renderer connects: where the gateway listens (a wildcard host is the
    loopback), else where the gateway itself connects."""
    out = []
    for ep in listen:
        m = _WILDCARD.match(ep)
        ep = f"{m['proto']}/127.0.0.1{m['rest']}" if m else ep
        if re.search(r":0($|[?#])", ep):
            raise CamerasUnavailable(
                f"the gateway listens on {ep} (any port): the cameras' renderer cannot "
                "find it; listen on a fixed port (--listen tcp/127.0.0.1:7447)"
            )
        out.append(ep)
    if not out:
        out = list(connect)
    if not out:
        raise CamerasUnavailable("the gateway neither listens nor connects: nowhere to publish")
    return out


def _renice(pid: int, nice: int) -> None:
    """Give every thread of process ``pid`` the priority ``nice`` (Linux's priority is
    per thread), where allowed: the renderer's low priority keeps frames from delaying
    the loop; a closing gateway has no loop left, and at nice 10 the renderer's exit
    took 3 s of a busy machine."""
    try:
        tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        tids = [pid]
    for tid in tids:
        with contextlib.suppress(OSError):  # PermissionError: no CAP_SYS_NICE; gone
            os.setpriority(os.PRIO_PROCESS, tid, nice)


class SimCameras:
    """The renderer process for ``rig``, rendering the model described by ``xml``."""

    provides = TOPICS

    def __init__(
        self, xml: str, model: mujoco.MjModel, rig: Rig | None = None, speed: float = 1.0
    ) -> None:
        self.rig = rig or Rig()
        self.xml = xml
        self.speed = speed
        self.feed = StateFeed.create(model)
        self._nq, self._nmocap = model.nq, model.nmocap
        self.proc: subprocess.Popen[bytes] | None = None
        self.ready = threading.Event()
        self.error: str | None = None
        self._stopping = False
        self._hub: Any = None
        #: images through Zenoh shared memory where the gateway's session has it on
        self.shared_memory = True
        #: the renderer's shared-memory pool for images (bytes; 0: plain bytes)
        self.shm_pool = 0
        #: the renderer's CPU priority (nice): below the gateway's, whose loop comes first
        self.nice = 10
        #: where the renderer's log goes (None: the gateway's stderr)
        self.stderr: IO[str] | None = None

    def rates(self) -> dict[str, float]:
        """Each image and camera_info topic at its camera's rate (Hz of the simulation's
        clock), the stereo JPEG at the eyes'; the calibration is sent on its own period
        in wall time (not declared)."""
        out = {s.topic: c.rate for c in self.rig.cameras for s in c.streams if s.kind != "calib"}
        eye = next(c for c in self.rig.cameras if c.name == "left_eye")
        out["/camera/kfc_compressed"] = eye.rate
        return out

    def serve(self, robot: Any) -> None:
        """The loop's hook: hand the renderer the state if it asked."""
        self.feed.serve(robot.data)

    def start(self, hub: Any) -> None:
        """Start the renderer with the gateway's Zenoh settings (``hub.node``)."""
        self._hub = hub
        node = hub.node
        session = Session(
            connect=renderer_endpoints(node.listen, node.connect),
            config_file=node.config_file,
            namespace=node.namespace,
            output_format=node.output_format,
            shared_memory=self.shared_memory,
        )
        settings = Settings(
            xml=self.xml,
            rig=self.rig,
            shm=self.feed.name,
            nq=self._nq,
            nmocap=self._nmocap,
            session=session,
            speed=self.speed,
            nice=self.nice,
        )
        env = {**os.environ}
        env.setdefault("MUJOCO_GL", "egl")
        if env["MUJOCO_GL"] in ("egl", "osmesa"):
            env.setdefault("PYOPENGL_PLATFORM", env["MUJOCO_GL"])
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "backends.sim.cameras.process"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            env=env,
            process_group=0,  # a terminal's Ctrl-C is the gateway's to act on (cli/shutdown.py)
        )
        children.register(self.proc)
        blob = msgspec.msgpack.encode(settings)
        assert self.proc.stdin is not None
        self.proc.stdin.write(b"%d\n" % len(blob) + blob)
        self.proc.stdin.flush()
        threading.Thread(target=self._watch, name="cameras-watch", daemon=True).start()

    def _watch(self) -> None:
        proc = self.proc
        assert proc is not None and proc.stdout is not None
        line = proc.stdout.readline().decode("utf-8", "replace").strip()
        if line.startswith("ready"):
            with contextlib.suppress(ValueError, TypeError, AttributeError):
                self.shm_pool = int(json.loads(line.removeprefix("ready") or "{}").get("shm", 0))
            log.info("cameras: %s", self.describe())
            self.ready.set()
        else:
            if self._stopping:  # stopped while it started (see stop)
                self.ready.set()
                return
            self.error = line.removeprefix("error ").strip() or "the renderer exited at start"
            self._fail(self.error)
            return
        rc = proc.wait()
        if not self._stopping:
            self.error = f"the renderer exited unexpectedly (code {rc})"
            self._fail(self.error)

    def _fail(self, message: str) -> None:
        log.error("cameras unavailable: %s (rgw sim --no-cameras runs without them)", message)
        self.ready.set()
        hub = self._hub
        if hub is not None:
            with contextlib.suppress(Exception):  # the gateway is closing
                hub.report("/camera/left_eye", "unavailable", f"cameras: {message}")

    @property
    def running(self) -> bool:
        """Whether the renderer is starting or serving: not failed, its process alive.

        ``_gateway/info`` answers the camera topics ``available`` only while this holds,
        so a client learns that a renderer died (no GL, a crash, a kill) instead of
        waiting on a silent topic."""
        proc = self.proc
        return self.error is None and proc is not None and proc.poll() is None

    def describe(self) -> str:
        """One line on the running renderer: its pid and how its images travel."""
        pid = self.proc.pid if self.proc is not None else 0
        how = (
            f"through Zenoh shared memory to local subscribers ({self.shm_pool >> 20} MiB pool)"
            if self.shm_pool
            else "as plain bytes"
        )
        return f"renderer ready (pid {pid}), images {how}"

    def wait_ready(self, timeout: float = _STARTUP_TIMEOUT) -> None:
        """Block until the renderer is up; raise CamerasUnavailable with its reason."""
        if not self.ready.wait(timeout):
            raise CamerasUnavailable(f"the renderer did not start within {timeout:g} s")
        if self.error is not None:
            raise CamerasUnavailable(self.error)

    def closing(self) -> None:
        """Ask the renderer to end, without waiting (:meth:`stop` waits): EOF on its
        stdin once it serves; SIGTERM while it still starts, since it reads its stdin
        only when ready and its start-up (the imports, the GL context) took 3.5 s on a
        busy machine, which a SIGTERM'd ``rgw sim`` waited out past its grace
        (cli/shutdown.py) and was cut short. It exits through its ``finally`` either
        way, its shared-memory pool released."""
        self._stopping = True
        proc = self.proc
        if proc is None:
            return
        if proc.poll() is None:
            _renice(proc.pid, os.getpriority(os.PRIO_PROCESS, 0))
            if not self.ready.is_set():
                with contextlib.suppress(OSError):
                    proc.terminate()
        if proc.stdin is not None:  # also when it has gone: the pipe is ours to close
            with contextlib.suppress(OSError):
                proc.stdin.close()

    def stop(self) -> None:
        self.closing()
        proc = self.proc
        if proc is not None:
            try:
                proc.wait(timeout=5)
            except (subprocess.TimeoutExpired, OSError):
                proc.kill()
                proc.wait(timeout=5)
            if proc.stdout is not None:
                proc.stdout.close()
        self.feed.close()
