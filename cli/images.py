"""Camera messages as image files, for ``rgw echo --save DIR`` (as ROS's image_saver).

A ``sensor_msgs/CompressedImage`` is written as it came (its ``format``: JPEG or PNG); a
``sensor_msgs/Image`` becomes a PNG: 8-bit colour (rgb8, bgr8, rgba8, bgra8), 8-bit grey
(mono8, 8UC1) or 16-bit grey (mono16, 16UC1: the depth cameras' millimetres). PNG is
written with the standard library (zlib and a CRC per chunk, RFC 2083), so saving needs
nothing the client install lacks. Files are named by their order (``000001.png`` ...)
inside the folder given, and written atomically (a temporary file, then a rename).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Any, Final

import numpy as np

from .exitcodes import USAGE, CliError

#: encoding -> (channels, bytes per channel, PNG colour type, swap to RGB order)
ENCODINGS: Final = {
    "rgb8": (3, 1, 2, False),
    "bgr8": (3, 1, 2, True),
    "8UC3": (3, 1, 2, False),
    "rgba8": (4, 1, 6, False),
    "bgra8": (4, 1, 6, True),
    "mono8": (1, 1, 0, False),
    "8UC1": (1, 1, 0, False),
    "mono16": (1, 2, 0, False),
    "16UC1": (1, 2, 0, False),
}
IMAGE_TYPES: Final = ("Image", "CompressedImage")


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png(pixels: np.ndarray) -> bytes:
    """A PNG of ``pixels``: (h, w) grey or (h, w, 3|4) colour, uint8 or uint16 (grey)."""
    h, w = pixels.shape[:2]
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    depth = 16 if pixels.dtype == np.uint16 else 8
    colour = {1: 0, 3: 2, 4: 6}[channels]
    rows = pixels.astype(">u2" if depth == 16 else np.uint8).reshape(h, -1)
    raw = np.hstack([np.zeros((h, 1), np.uint8), rows.view(np.uint8).reshape(h, -1)])
    header = struct.pack(">IIBBBBB", w, h, depth, colour, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(raw.tobytes(), 6))
        + _chunk(b"IEND", b"")
    )


def encode(msg: Any) -> tuple[bytes, str, str]:
    """(file bytes, extension, a description) of an Image or CompressedImage message."""
    if type(msg).__name__ == "CompressedImage":
        fmt = (msg.format or "").lower()
        ext = "png" if "png" in fmt else "jpg" if ("jpeg" in fmt or "jpg" in fmt) else ""
        if not ext:
            raise CliError(f"--save: a CompressedImage in format {msg.format!r} (jpeg or png)")
        return bytes(msg.data), ext, f"{msg.format}, {len(msg.data):,} bytes"
    spec = ENCODINGS.get(msg.encoding)
    if spec is None:
        known = ", ".join(ENCODINGS)
        raise CliError(f"--save: cannot write encoding {msg.encoding!r} as PNG; known: {known}")
    channels, size, _, swap = spec
    h, w = int(msg.height), int(msg.width)
    row = w * channels * size
    data = bytes(msg.data)
    if msg.step < row or len(data) < msg.step * h:
        raise CliError(
            f"--save: {w}x{h} {msg.encoding} needs {row * h} bytes (step {msg.step}), "
            f"got {len(data)}"
        )
    dtype = np.dtype(np.uint16).newbyteorder(">" if msg.is_bigendian else "<")
    rows = np.frombuffer(data, np.uint8, msg.step * h).reshape(h, msg.step)[:, :row]
    px = (rows.copy().view(dtype) if size == 2 else rows).reshape(
        (h, w) if channels == 1 else (h, w, channels)
    )
    if swap:
        px = px[..., [2, 1, 0, 3][:channels]]
    return png(px), "png", f"{w}x{h} {msg.encoding}"


class Saver:
    """Writes each message into ``folder`` as the next numbered file."""

    def __init__(self, folder: str, type_name: str) -> None:
        if type_name not in IMAGE_TYPES:
            raise CliError(f"--save writes camera images; this topic carries {type_name}", USAGE)
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise CliError(f"--save: {self.folder} is a file; give a folder", USAGE)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.count = 0

    def save(self, msg: Any) -> str:
        body, ext, what = encode(msg)
        self.count += 1
        path = self.folder / f"{self.count:06d}.{ext}"
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_bytes(body)
        tmp.replace(path)
        return f"wrote {path} ({what})"
