"""The renderer process's work: render what is watched, when it is due, and publish it.

A camera is *watched* while any of its topics has a subscriber (Zenoh's matching
status); only watched cameras render, only watched topics are built and sent. Frames
are due on the simulation clock (every 1/rate s of simulated time), so stamps are
evenly spaced in the robot's time whatever the simulation speed; a frame the renderer
cannot make in time is skipped, not queued.

Every sample carries an attachment: the wall-clock time (int64 ns, little-endian) at
which the state it shows was taken, so a subscriber can measure the frame's latency.
"""

from __future__ import annotations

import logging
import os
import struct
import threading
import time
from typing import Any, Final

import msgspec
import mujoco
import numpy as np
import simplejpeg
import zenoh

from gateway.robot.cameras import CameraSpec, Rig
from gateway.transport.codec import CODEC, Format
from gateway.transport.keys import key_of
from gateway.transport.node import QOS, encoding_of
from schemas import CompressedImage, Header, Image, String, Time

from .calibration import Intrinsics, camera_info, stereo_calibration
from .feed import StateFeed
from .model import sensor_model
from .render import Renderer, depth_mm, downscale
from .settings import Settings, zenoh_config
from .shm import SharedImages, pool_size

log = logging.getLogger("robot_gateway.cameras")

JPEG_QUALITY: Final = 85
CALIB_PERIOD: Final = 1.0  # s (wall) between two calibration messages while watched
_IMAGES: Final = frozenset({"rgb", "depth", "resize", "jpeg"})
_QOS: Final = {
    "rgb": "image",
    "depth": "image",
    "resize": "image",
    "jpeg": "image",
    "info": "sensor",
    "calib": "sensor",
}


def _matching(status: Any) -> bool:
    # zenoh-python returns a MatchingStatus (its stubs say bool)
    return bool(getattr(status, "matching", status))


class _Topic:
    """One publisher, and whether anything subscribes to it now."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: str,
        fmt: Format,
        wake: threading.Event,
        shm: SharedImages | None = None,
    ) -> None:
        self.kind = kind
        self.key = key
        self._wake = wake
        self._shm = shm if kind in _IMAGES else None
        self.pub = session.declare_publisher(key, encoding=encoding_of(fmt), **QOS[_QOS[kind]])
        self.matched = _matching(self.pub.matching_status)
        self._listener = self.pub.declare_matching_listener(self._on_matching)

    def _on_matching(self, status: Any) -> None:
        self.matched = _matching(status)
        log.info("%s: %s", self.key, "watched" if self.matched else "no longer watched")
        self._wake.set()

    def put(self, payload: bytes, attachment: bytes) -> None:
        self.pub.put(self._shm.wrap(payload) if self._shm else payload, attachment=attachment)

    def close(self) -> None:
        self._listener.undeclare()
        self.pub.undeclare()


class _Camera:
    def __init__(self, spec: CameraSpec, topics: dict[str, _Topic], frame: dict[str, str]) -> None:
        self.spec = spec
        self.intr = Intrinsics.of(spec)
        self.topics = topics
        self.frame = frame
        self.period = 1.0 / spec.rate
        self.next_due = 0.0

    def watched(self, *kinds: str) -> bool:
        return any(t.matched for k, t in self.topics.items() if not kinds or k in kinds)


def _frame_bytes(rig: Rig) -> list[int]:
    """The size of one frame of every image topic (the JPEG's at most a quarter)."""
    out = []
    for c in rig.cameras:
        for st in c.streams:
            w, h = rig.resize if st.kind == "resize" else (c.width, c.height)
            out.append(w * h * {"rgb": 3, "resize": 3, "depth": 2}.get(st.kind, 0))
    eyes = [c for c in rig.cameras if c.name in ("left_eye", "right_eye")]
    return [*out, sum(3 * c.width * c.height for c in eyes) // 4]


def _profile_period() -> float:
    try:
        return max(0.0, float(os.environ.get("RGW_CAMERA_PROFILE", "0") or 0))
    except ValueError:
        return 0.0


class CameraServer:
    """Everything the renderer process holds: model, state feed, GL, Zenoh publishers."""

    def __init__(self, settings: Settings) -> None:
        self.rig = settings.rig
        self.speed = settings.speed
        self.model = sensor_model(settings.xml, self.rig)
        if (self.model.nq, self.model.nmocap) != (settings.nq, settings.nmocap):
            raise ValueError(
                f"the renderer's model (nq {self.model.nq}, nmocap {self.model.nmocap}) is "
                f"not the simulation's (nq {settings.nq}, nmocap {settings.nmocap})"
            )
        self.data = mujoco.MjData(self.model)
        self.feed = StateFeed.attach(settings.shm, settings.nq, settings.nmocap)
        self.renderer = Renderer(self.model, self.rig.cameras)
        s = settings.session
        self.fmt: Format = "json" if s.output_format == "json" else "msgpack"
        conf = zenoh_config(s)
        self.session = zenoh.open(conf)
        #: the images' shared-memory pool; None: plain bytes (off, or not on this host)
        self.shm = (
            SharedImages.open(conf, pool_size(_frame_bytes(self.rig))) if s.shared_memory else None
        )
        self._wake = threading.Event()

        def topic(name: str, kind: str) -> _Topic:
            key = key_of(name, s.namespace)
            return _Topic(self.session, key, kind, self.fmt, self._wake, self.shm)

        self.cameras: list[_Camera] = []
        for spec in self.rig.cameras:
            topics = {st.kind: topic(st.topic, st.kind) for st in spec.streams}
            frames = {st.kind: st.frame_id for st in spec.streams}
            self.cameras.append(_Camera(spec, topics, frames))
        self.left, self.right = (
            next(c for c in self.cameras if c.spec.name == n) for n in ("left_eye", "right_eye")
        )
        self.jpeg = topic("/camera/kfc_compressed", "jpeg")
        self.calib = topic("/camera/kfc_calib_data", "calib")
        self._calib_payload = CODEC.encode(
            String(data=msgspec.json.encode(stereo_calibration(self.rig)).decode()), self.fmt
        )
        self._calib_sent = -1e9
        self.resize = self.rig.resize
        #: time per stage (RGW_CAMERA_PROFILE=SECONDS logs it that often)
        self.profile = self.renderer.profile
        self._profile_every = _profile_period()

    def wake(self) -> None:
        self._wake.set()

    def _active(self) -> list[_Camera]:
        out = [c for c in self.cameras if c.watched()]
        if self.jpeg.matched:
            out += [c for c in (self.left, self.right) if c not in out]
        return out

    # --- the loop -------------------------------------------------------------------

    def run(self, stop: threading.Event) -> None:
        m, d = self.model, self.data
        while not stop.is_set():
            if self.calib.matched and time.monotonic() - self._calib_sent > CALIB_PERIOD:
                self.calib.put(self._calib_payload, struct.pack("<q", time.time_ns()))
                self._calib_sent = time.monotonic()
            active = self._active()
            if not active:
                self._wake.wait(CALIB_PERIOD if self.calib.matched else 1.0)
                self._wake.clear()
                continue
            prof = self.profile
            t0 = time.perf_counter()
            t = self.feed.snapshot(d)
            t0 = prof.add("state", t0)
            if t is None:  # the simulation is paused or gone
                self._wake.wait(0.05)
                self._wake.clear()
                continue
            wall_ns = time.time_ns()
            due = [c for c in active if t >= c.next_due]
            if self.jpeg.matched and (self.left in due) != (self.right in due):
                # the pair's JPEG needs both eyes of one instant: an eye watched alone
                # first runs on its own schedule, and the other, woken later, would
                # never be due in the same round; rendered together, they share one
                due += [c for c in (self.left, self.right) if c not in due]
            if due:
                mujoco.mj_kinematics(m, d)
                mujoco.mj_camlight(m, d)
                prof.add("kinematics", t0)
                self._frames(due, t, wall_ns)
                for c in due:
                    nxt = c.next_due + c.period
                    c.next_due = nxt if nxt > t else t + c.period
                # the frames took time: the simulation went on meanwhile
                t += (time.time_ns() - wall_ns) * 1e-9 * self.speed
            wait = min(c.next_due for c in active) - t
            if wait > 0:
                t0 = time.perf_counter()
                self._wake.wait(min(wait / self.speed if self.speed > 0 else 0.0, 0.1))
                self._wake.clear()
                prof.add("idle", t0)
            if self._profile_every and time.perf_counter() - prof.since > self._profile_every:
                log.info("%s", prof.summary())
                prof.reset()

    def _frames(self, due: list[_Camera], t: float, wall_ns: int) -> None:
        stamp = Time.from_seconds(t)
        att = struct.pack("<q", wall_ns)
        eyes: dict[str, np.ndarray] = {}
        for c in due:
            info = c.topics.get("info")
            if info is not None and info.matched:
                info.put(CODEC.encode(camera_info(c.intr, c.frame["info"], stamp), self.fmt), att)
            rgb_t, depth_t, resize_t = (c.topics.get(k) for k in ("rgb", "depth", "resize"))
            is_eye = c in (self.left, self.right)
            want_rgb = bool(rgb_t and rgb_t.matched) or (is_eye and self.jpeg.matched)
            want_depth = bool(depth_t and depth_t.matched)
            want_resize = bool(resize_t and resize_t.matched)
            rgb = depth = None
            if want_rgb or want_depth:
                rgb, depth = self.renderer.render(
                    self.data, c.spec.name, c.spec.width, c.spec.height, want_rgb, want_depth
                )
                self.profile.frame(c.spec.name)
            if rgb is not None:
                if rgb_t is not None and rgb_t.matched:
                    self._image(rgb_t, c, stamp, rgb, "rgb8", c.frame["rgb"], att)
                if is_eye and self.jpeg.matched:  # the next eye reuses the buffer
                    eyes[c.spec.name] = rgb.copy()
            if depth is not None and depth_t is not None and c.spec.depth is not None:
                t0 = time.perf_counter()
                mm = depth_mm(depth, *c.spec.depth)
                self.profile.add("convert", t0)
                self._image(depth_t, c, stamp, mm, "16UC1", c.frame["depth"], att)
            if want_resize and resize_t is not None:
                small = downscale(rgb, *self.resize) if rgb is not None else None
                if small is None:
                    small, _ = self.renderer.render(self.data, c.spec.name, *self.resize)
                if small is not None:
                    self._image(resize_t, c, stamp, small, "rgb8", c.frame["resize"], att)
        if self.jpeg.matched and len(eyes) == 2:
            t0 = time.perf_counter()
            both = np.hstack([eyes["left_eye"], eyes["right_eye"]])
            jpeg = simplejpeg.encode_jpeg(both, quality=JPEG_QUALITY, colorspace="RGB")
            msg = CompressedImage(
                header=Header(stamp=stamp, frame_id="kfc_compressed"), format="jpeg", data=jpeg
            )
            payload = CODEC.encode(msg, self.fmt)
            t0 = self.profile.add("encode", t0)
            self.jpeg.put(payload, att)
            self.profile.add("publish", t0)

    def _image(
        self,
        topic: _Topic,
        c: _Camera,
        stamp: Time,
        pixels: np.ndarray,
        encoding: str,
        frame_id: str,
        att: bytes,
    ) -> None:
        t0 = time.perf_counter()
        h, w = pixels.shape[:2]
        msg = Image(
            header=Header(stamp=stamp, frame_id=frame_id),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=w * pixels.itemsize * (pixels.shape[2] if pixels.ndim == 3 else 1),
            data=pixels.tobytes(),
        )
        payload = CODEC.encode(msg, self.fmt)
        t0 = self.profile.add("encode", t0)
        topic.put(payload, att)
        self.profile.add("publish", t0)

    def close(self) -> None:
        for c in self.cameras:
            for t in c.topics.values():
                t.close()
        self.jpeg.close()
        self.calib.close()
        self.session.close()
        self.renderer.close()
        self.feed.close()
