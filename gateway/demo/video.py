"""A camera's frames of one episode, encoded to MP4 with PyAV (FFmpeg's libraries).

LeRobot reads a frame by its timestamp (``from_timestamp`` of the episode in the file
plus the row's ``timestamp``), so frame ``k`` gets the presentation time ``k / fps``
exactly: the time base is ``1 / fps`` and the pts is the frame's index. LeRobot
encodes with ``libsvtav1``, ``yuv420p``, a keyframe every 2 frames (``g=2``) and
``crf=30``; the PyAV wheels here may lack SVT-AV1, so :func:`video_codec` takes the
first of AV1, H.264 and MPEG-4 that this FFmpeg can encode (all of them decode with
PyAV and torchcodec, lerobot's two decoders), with the same short GOP so a seek lands
on the frame asked for.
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

#: The encoders tried, best first (LeRobot's default first).
CODECS: Final = ("libsvtav1", "libaom-av1", "libx264", "h264", "libopenh264", "mpeg4")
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
            options.update(crf="30", preset="12")
        elif self.codec in ("libx264",):
            options.update(crf="23", preset="ultrafast")
        stream: Any = self._out.add_stream(self.codec, rate=fps, options=options)
        stream.width, stream.height, stream.pix_fmt = width, height, PIX_FMT
        stream.time_base = Fraction(1, fps)
        if self.codec in ("mpeg4", "h264"):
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
        frame.time_base = self._stream.time_base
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
