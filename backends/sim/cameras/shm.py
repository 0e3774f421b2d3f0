"""Zenoh shared memory for the renderer's images: one pool, one copy in, a reference out.

A sample whose payload lives in a Zenoh shared-memory buffer travels between sessions
on the same host as a reference: the renderer writes a frame into the pool once, the
gateway's session routes the reference to its local clients, and each of them maps the
same pages. A session that cannot map them (another host, or shared memory off in its
configuration) gets the bytes: the gateway copies them out for that link alone, so a
plain TCP or TLS client elsewhere receives every frame as before.

Zenoh (1.x) enables shared memory by default (``transport/shared_memory/enabled``) and
already moves large messages into an internal pool of its own (``transport_optimization``,
16 MiB) when both ends can; writing the frame into the renderer's own pool saves the
copy into a Python ``bytes`` and then into that pool, and sizes the pool for the rig.

Allocation never waits: when the pool is full (subscribers still hold old frames),
freed chunks are collected and the pool defragmented; if there is still no room, the
frame goes out as plain bytes (:attr:`SharedImages.fallbacks` counts them).
"""

from __future__ import annotations

import json
import logging
from typing import Any, Final

import zenoh

log = logging.getLogger("robot_gateway.cameras")

MIN_POOL: Final = 16 * 1024 * 1024  # B: Zenoh's own transport pool
MAX_POOL: Final = 256 * 1024 * 1024  # B
FRAMES_PER_STREAM: Final = 4  # in flight per topic: the renderer's, the gateway's, readers'


def enabled(conf: zenoh.Config) -> bool:
    """Whether a session opened with ``conf`` uses shared memory (Zenoh's default: yes)."""
    try:
        return bool(json.loads(conf.get_json("transport/shared_memory/enabled")))
    except (zenoh.ZError, ValueError):
        return False


def pool_size(frame_bytes: list[int]) -> int:
    """Room for a few frames of every image topic, within [16, 256] MiB."""
    return max(MIN_POOL, min(MAX_POOL, FRAMES_PER_STREAM * sum(frame_bytes)))


class SharedImages:
    """A Zenoh shared-memory pool that image payloads are copied into before ``put``."""

    def __init__(self, size: int) -> None:
        from zenoh.shm import Defragment, GarbageCollect, ShmProvider

        self.size = size
        self._provider = ShmProvider.default_backend(size)
        # never blocks: collect freed chunks, then defragment, else fail (and fall back)
        self._policy = GarbageCollect(Defragment())
        #: frames sent through shared memory, and as plain bytes for want of room
        self.sent = 0
        self.fallbacks = 0
        self._full = False

    @classmethod
    def open(cls, conf: zenoh.Config, size: int) -> SharedImages | None:
        """A pool for a session opened with ``conf``; None (said in the log) when that
        session has shared memory off, or this machine cannot make the pool."""
        if not enabled(conf):
            log.info("images as plain bytes: transport/shared_memory/enabled is false")
            return None
        try:
            pool = cls(size)
        except Exception as e:  # no zenoh.shm in this build, no /dev/shm, no room
            log.warning("images as plain bytes: no Zenoh shared memory here (%s)", e)
            return None
        log.info("images through Zenoh shared memory (a %d MiB pool)", size >> 20)
        return pool

    def wrap(self, payload: bytes) -> Any:
        """``payload`` in a shared-memory buffer for ``put``, or itself if no room."""
        try:
            buf = self._provider.alloc(len(payload), self._policy)
        except zenoh.ZError:
            if not self._full:
                log.warning(
                    "the %d MiB shared-memory pool is full (subscribers hold old frames): "
                    "frames go as plain bytes until it has room",
                    self.size >> 20,
                )
            self._full = True
            self.fallbacks += 1
            return payload
        self._full = False
        buf[0 : len(payload)] = payload
        self.sent += 1
        return buf
