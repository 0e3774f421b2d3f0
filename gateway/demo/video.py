"""A camera's frames of one episode, encoded to MP4 with PyAV (FFmpeg's libraries).

LeRobot reads a frame by its timestamp (``from_timestamp`` of the episode in the file
plus the row's ``timestamp``), so frame ``k`` gets the presentation time ``k / fps``
exactly: frames are stamped in a time base of ``1 / fps`` with their index as pts
(kept apart from the stream's, which the MP4 muxer changes to 1/15360 once it writes
the header). The encoder is LeRobot's default, SVT-AV1 (``libsvtav1``, ``yuv420p``, a
keyframe every 2 frames ``g=2``, ``crf`` 30) with one thread per camera (``lp=1``, what
LeRobot's ``encoder_threads`` sets; SVT-AV1 starts ~20 otherwise, on a shared 2-core
machine); where the FFmpeg build lacks it, H.264 (libx264, ``ultrafast``) or MPEG-4
with the same GOP. LeRobot decodes all three with PyAV and torchcodec.
"""

from __future__ import annotations

import os
from fractions import Fraction
from functools import cache
from pathlib import Path
from typing import Any, Final

import av
import numpy as np
import numpy.typing as npt

#: The encoders tried, in order.
CODECS: Final = ("libsvtav1", "libx264", "mpeg4")
#: LeRobot's encoder settings that every codec here understands.
GOP: Final = 2
PIX_FMT: Final = "yuv420p"


class VideoError(RuntimeError):
    """The video could not be encoded (no encoder, or a frame of the wrong size)."""


@cache
def video_codec() -> str:
    """The first encoder of :data:`CODECS` that this FFmpeg has and that opens."""
    for name in CODECS:
        try:
            codec = av.codec.Codec(name, "w")
        except (av.codec.codec.UnknownCodecError, ValueError):
            continue
        if codec.type == "video":
            return name
    raise VideoError(f"FFmpeg (PyAV {av.__version__}) has none of the encoders {CODECS}")


class VideoWriter:
    """Frames (H x W x 3 uint8 RGB) into ``part`` as MP4; :meth:`close` finishes the
    file, :meth:`commit` renames it into place (a reader never sees half a video)."""

    def __init__(self, part: Path, *, width: int, height: int, fps: int) -> None:
        if fps <= 0:
            raise VideoError(f"fps must be positive, got {fps}")
        self.part = part
        self.width, self.height, self.fps = width, height, fps
        self.frames = 0
        self.codec = video_codec()
        part.parent.mkdir(parents=True, exist_ok=True)
        self._out: Any = av.open(str(part), "w", format="mp4")
        options = {"g": str(GOP)}
        if self.codec == "libsvtav1":
            os.environ.setdefault("SVT_LOG", "1")  # its log at errors only
            options.update({"crf": "30", "preset": "12", "svtav1-params": "lp=1"})
        elif self.codec == "libx264":
            options.update(crf="23", preset="ultrafast", threads="1")
        stream: Any = self._out.add_stream(self.codec, rate=fps, options=options)
        stream.width, stream.height, stream.pix_fmt = width, height, PIX_FMT
        self.time_base = Fraction(1, fps)
        stream.time_base = self.time_base
        if self.codec == "mpeg4":
            stream.bit_rate = max(200_000, width * height * fps // 4)
        stream.gop_size = GOP
        self._stream = stream
        self._closed = False

    def add(self, rgb: npt.NDArray[np.uint8]) -> None:
        """Encode the next frame (its pts is its index: time ``frames / fps``)."""
        if rgb.shape != (self.height, self.width, 3) or rgb.dtype != np.uint8:
            raise VideoError(
                f"a frame must be {self.height}x{self.width}x3 uint8, "
                f"got {'x'.join(map(str, rgb.shape))} {rgb.dtype}"
            )
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        frame = frame.reformat(format=PIX_FMT)
        frame.pts = self.frames
        frame.time_base = self.time_base
        for packet in self._stream.encode(frame):
            self._out.mux(packet)
        self.frames += 1

    def close(self) -> None:
        """Flush the encoder and finish the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            for packet in self._stream.encode(None):
                self._out.mux(packet)
        finally:
            self._out.close()

    def commit(self, path: Path) -> None:
        """Finish the file and rename it to ``path``."""
        self.close()
        path.parent.mkdir(parents=True, exist_ok=True)
        os.replace(self.part, path)

    def discard(self) -> None:
        """Drop the file: the episode is not kept."""
        try:
            self.close()
        finally:
            self.part.unlink(missing_ok=True)
