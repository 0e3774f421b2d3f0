"""The map folder: maps in Nav2 map_server's format, saved atomically.

A map ``NAME`` is two files: ``NAME.yaml`` (image, mode trinary, resolution, origin [x,
y, yaw], negate, occupied_thresh, free_thresh) and ``NAME.pgm`` (binary P5, 8 bit: 0
occupied, 254 free, 205 unknown, top row first), so map_server, slam_toolbox and any map
tool read them unchanged. Loading follows map_server's trinary rule on
``p = (255 - value) / 255``: occupied when ``p > occupied_thresh``, free when ``p <
free_thresh``, unknown otherwise.

Atomicity: a save writes both files into a hidden temporary folder beside the maps,
flushes them to disk, moves the image into place and then hard-links the YAML into place
(a link never replaces an existing file). A map is listed only when its YAML parses and
its image is complete (the header's size matches the file), so a save killed at any
point leaves the old map or none, never half of one. Names follow the interface's rule
(letters, digits, underscore), so a name is a plain file name and cannot leave the
folder. Nothing is deleted except by :meth:`MapStore.remove`.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import yaml
from numpy.typing import NDArray

from schemas import CommandError
from schemas.navigation import check_map_name

OCCUPIED: Final = 100
FREE: Final = 0
UNKNOWN: Final = -1
#: map_saver's thresholds (those of ROS's map_server, under which 205 reads as unknown)
OCCUPIED_THRESH: Final = 0.65
FREE_THRESH: Final = 0.196
MAX_CELLS: Final = 25_000_000  # a 250 m x 250 m map at 5 cm


class MapError(Exception):
    """A map cannot be read, written or found; the message says why."""


@dataclass
class GridMap:
    """An occupancy grid as nav_msgs/OccupancyGrid has it: ``cells[row, col]`` with row 0
    at the origin's y (the bottom), values -1 unknown, 0 free, 100 occupied; the
    ``origin`` (x, y, yaw) is the pose of cell (0, 0)'s lower-left corner in ``map``."""

    cells: NDArray[np.int8]
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.cells.ndim != 2 or self.cells.size == 0:
            raise ValueError(f"cells must be a non-empty 2D array, got shape {self.cells.shape}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(
                f"resolution must be a positive number of m/cell, got {self.resolution}"
            )
        if not all(math.isfinite(v) for v in self.origin):
            raise ValueError(f"origin must be finite, got {self.origin}")
        if self.origin[2] != 0.0:
            raise ValueError("origin yaw must be 0 (rotated maps are not supported)")

    @property
    def height(self) -> int:
        return int(self.cells.shape[0])

    @property
    def width(self) -> int:
        return int(self.cells.shape[1])

    def to_pgm(self) -> bytes:
        shade = np.full(self.cells.shape, 205, np.uint8)
        shade[self.cells == FREE] = 254
        shade[self.cells == OCCUPIED] = 0
        header = f"P5\n# robot-gateway map\n{self.width} {self.height}\n255\n".encode()
        return header + np.flipud(shade).tobytes()

    def yaml_text(self, image: str) -> str:
        x, y, yaw = self.origin
        return (
            f"image: {image}\nmode: trinary\nresolution: {self.resolution!r}\n"
            f"origin: [{x!r}, {y!r}, {yaw!r}]\nnegate: 0\n"
            f"occupied_thresh: {OCCUPIED_THRESH}\nfree_thresh: {FREE_THRESH}\n"
        )


def _pgm_header(data: bytes) -> tuple[int, int, int, int]:
    """(width, height, maxval, offset of the pixels) of a binary PGM."""
    tokens: list[bytes] = []
    i = 0
    while len(tokens) < 4:
        while i < len(data) and data[i : i + 1].isspace():
            i += 1
        if data[i : i + 1] == b"#":
            while i < len(data) and data[i : i + 1] != b"\n":
                i += 1
            continue
        j = i
        while j < len(data) and not data[j : j + 1].isspace():
            j += 1
        if j == i:
            raise MapError("the image header is truncated")
        tokens.append(data[i:j])
        i = j
    if tokens[0] != b"P5":
        raise MapError("the image is not a binary PGM (P5)")
    try:
        w, h, maxval = (int(t) for t in tokens[1:])
    except ValueError as e:
        raise MapError("the image header is not numeric") from e
    if not (w > 0 and h > 0 and w * h <= MAX_CELLS and 0 < maxval < 256):
        raise MapError(f"unsupported image: {w} x {h}, maxval {maxval}")
    return w, h, maxval, i + 1


class MapStore:
    """The maps in ``folder`` (created if missing)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder).absolute()
        self.folder.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        for leftover in self.folder.glob(".saving-*"):  # of a save killed midway
            shutil.rmtree(leftover, ignore_errors=True)

    def _paths(self, name: str) -> tuple[Path, Path]:
        check_map_name("map_name", name)
        return self.folder / f"{name}.yaml", self.folder / f"{name}.pgm"

    def names(self) -> list[str]:
        """The complete maps, sorted."""
        out = []
        for p in sorted(self.folder.glob("*.yaml")):
            try:
                self._paths(p.stem)
                self.load(p.stem)
            except (CommandError, MapError):
                continue
            out.append(p.stem)
        return out

    def exists(self, name: str) -> bool:
        try:
            self.load(name)
        except MapError:
            return False
        return True

    def path(self, name: str) -> Path:
        return self._paths(name)[0]

    def _meta(self, yml: Path) -> dict[str, Any]:
        try:
            meta = yaml.safe_load(yml.read_text())
        except FileNotFoundError as e:
            raise MapError(f"no map named {yml.stem!r} in {self.folder}") from e
        except (OSError, yaml.YAMLError, UnicodeDecodeError) as e:
            raise MapError(f"{yml.name} is not readable YAML: {e}") from e
        if not isinstance(meta, dict):
            raise MapError(f"{yml.name} is not a map_server YAML file")
        return meta

    def load(self, name: str) -> GridMap:
        yml, _ = self._paths(name)
        meta = self._meta(yml)
        try:
            image = str(meta["image"])
            res = float(meta["resolution"])
            ox, oy, oyaw = (float(v) for v in meta["origin"])
            negate = int(meta.get("negate", 0))
            occ_t = float(meta.get("occupied_thresh", OCCUPIED_THRESH))
            free_t = float(meta.get("free_thresh", FREE_THRESH))
        except (KeyError, TypeError, ValueError) as e:
            raise MapError(f"{yml.name} lacks or garbles a map_server field: {e}") from e
        img = (yml.parent / image).resolve()
        if img.parent != self.folder.resolve():
            raise MapError(f"{yml.name} names an image outside the map folder")
        try:
            data = img.read_bytes()
        except OSError as e:
            raise MapError(f"the image {image} of {name!r} is missing") from e
        w, h, maxval, off = _pgm_header(data)
        if len(data) - off != w * h:
            raise MapError(f"the image {image} is incomplete ({len(data) - off} of {w * h} bytes)")
        shade = np.flipud(np.frombuffer(data, np.uint8, w * h, off).reshape(h, w)) / maxval
        p = shade if negate else 1.0 - shade
        cells = np.full((h, w), UNKNOWN, np.int8)
        cells[p > occ_t] = OCCUPIED
        cells[p < free_t] = FREE
        try:
            return GridMap(cells, res, (ox, oy, oyaw))
        except ValueError as e:
            raise MapError(f"{yml.name}: {e}") from e

    def save(self, name: str, grid: GridMap) -> Path:
        """Write ``grid`` as map ``name``; refuses a name that exists (remove it first)."""
        yml, pgm = self._paths(name)
        with self._lock:
            if yml.exists():
                raise MapError(f"a map named {name!r} exists already; remove it first")
            tmp = Path(tempfile.mkdtemp(prefix=".saving-", dir=self.folder))
            try:
                for path, data in (
                    (tmp / pgm.name, grid.to_pgm()),
                    (tmp / yml.name, grid.yaml_text(pgm.name).encode()),
                ):
                    with open(path, "wb") as f:
                        f.write(data)
                        f.flush()
                        os.fsync(f.fileno())
                # no YAML yet, so any image under this name is a leftover of a killed save
                os.replace(tmp / pgm.name, pgm)
                try:
                    os.link(tmp / yml.name, yml)  # never replaces: an existing map stays
                except FileExistsError as e:
                    raise MapError(f"a map named {name!r} appeared during the save") from e
                _fsync_dir(self.folder)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
        return yml

    def remove(self, name: str) -> None:
        yml, pgm = self._paths(name)
        with self._lock:
            if not yml.exists():
                raise MapError(f"no map named {name!r} in {self.folder}")
            yml.unlink()  # first the YAML: from here on the map is not listed
            pgm.unlink(missing_ok=True)
            _fsync_dir(self.folder)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
