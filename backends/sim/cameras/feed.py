"""The simulation's state for the renderer, through one shared-memory block.

The renderer asks for a snapshot (``request`` += 1); the simulation's loop, once per
cycle, compares two counters and, only when asked, copies the time, ``qpos`` and the
mocap poses into the block and sets ``ack`` = ``request``. So the loop does no camera
work unless a camera is about to render, and then a copy of a few hundred bytes; the
renderer reads a consistent state, at most one control period old.

Layout (float64 / uint64, native order): request, ack, time, then qpos[nq],
mocap_pos[nmocap, 3], mocap_quat[nmocap, 4].
"""

from __future__ import annotations

import time
from multiprocessing import resource_tracker, shared_memory
from typing import Any

import mujoco
import numpy as np

_HEADER = 3


class StateFeed:
    """One end of the block: ``owner`` (the simulation) creates it, the renderer attaches."""

    def __init__(self, shm: shared_memory.SharedMemory, nq: int, nmocap: int, owner: bool) -> None:
        self._shm = shm
        self.nq, self.nmocap = nq, nmocap
        self.owner = owner
        buf: Any = shm.buf
        self._ctl = np.ndarray((2,), np.uint64, buffer=buf)
        n = _HEADER + nq + 7 * nmocap
        self._f = np.ndarray((n,), np.float64, buffer=buf)
        self._qpos = self._f[_HEADER : _HEADER + nq]
        self._mpos = self._f[_HEADER + nq : _HEADER + nq + 3 * nmocap].reshape(nmocap, 3)
        self._mquat = self._f[_HEADER + nq + 3 * nmocap :].reshape(nmocap, 4)

    @classmethod
    def create(cls, model: mujoco.MjModel) -> StateFeed:
        size = 8 * (_HEADER + model.nq + 7 * model.nmocap)
        shm = shared_memory.SharedMemory(create=True, size=size)
        feed = cls(shm, model.nq, model.nmocap, owner=True)
        feed._ctl[:] = 0
        return feed

    @classmethod
    def attach(cls, name: str, nq: int, nmocap: int) -> StateFeed:
        shm = shared_memory.SharedMemory(name=name, create=False)
        # Python 3.11 registers an attached block with this process's resource
        # tracker, which would unlink it when the renderer exits: the owner does that.
        resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]
        return cls(shm, nq, nmocap, owner=False)

    @property
    def name(self) -> str:
        return self._shm.name

    # --- the simulation's side (its loop thread) ------------------------------------------

    def serve(self, data: mujoco.MjData) -> None:
        """Copy the state if the renderer asked for it; otherwise two loads and a compare."""
        ctl = self._ctl
        req = ctl[0]
        if req == ctl[1]:
            return
        self._f[2] = data.time
        self._qpos[:] = data.qpos
        if self.nmocap:
            self._mpos[:] = data.mocap_pos
            self._mquat[:] = data.mocap_quat
        ctl[1] = req

    # --- the renderer's side ------------------------------------------------------------

    def snapshot(self, data: mujoco.MjData, timeout: float = 0.1) -> float | None:
        """Ask for the state, wait for it, load it into ``data``; the simulation time, or
        None when the loop did not answer within ``timeout`` s (paused or stopped)."""
        ctl = self._ctl
        req = ctl[0] + np.uint64(1)
        ctl[0] = req
        deadline = time.monotonic() + timeout
        while ctl[1] != req:
            if time.monotonic() > deadline:
                return None
            time.sleep(0.0002)
        data.qpos[:] = self._qpos
        if self.nmocap:
            data.mocap_pos[:] = self._mpos
            data.mocap_quat[:] = self._mquat
        return float(self._f[2])

    def close(self) -> None:
        del self._ctl, self._f, self._qpos, self._mpos, self._mquat
        self._shm.close()
        if self.owner:
            self._shm.unlink()
