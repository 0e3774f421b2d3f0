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
import stat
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

from .map_limits import (
    MAX_ORIGIN_M,
    MAX_PGM_BYTES,
    MAX_PGM_HEADER_BYTES,
    MAX_RESOLUTION,
    MAX_YAML_BYTES,
    MIN_RESOLUTION,
    RULE,
    size_problem,
)

OCCUPIED: Final = 100
FREE: Final = 0
UNKNOWN: Final = -1
#: map_saver's thresholds (those of ROS's map_server, under which 205 reads as unknown)
OCCUPIED_THRESH: Final = 0.65
FREE_THRESH: Final = 0.196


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
        problem = size_problem(self.width, self.height, self.resolution)
        if problem:
            raise ValueError(problem)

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


class _NoAliases(yaml.SafeLoader):  # type: ignore[misc]  # PyYAML ships no types
    """PyYAML's safe loader without anchors and aliases: a map_server YAML has none, and
    nested aliases make a few hundred bytes expand to gigabytes ("billion laughs")."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise MapError("YAML anchors and aliases (&a, *a) are not allowed in a map file")
        return super().compose_node(parent, index)


def _read_capped(path: Path, limit: int, what: str, head: int | None = None) -> tuple[bytes, int]:
    """The bytes of the regular file ``path`` (its first ``head`` only, if given) and its
    size; refuses anything else (a FIFO, a device, a folder) without blocking on it, and
    a file over ``limit`` bytes before reading it."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise
    except OSError as e:
        raise MapError(f"{what} {path.name} cannot be opened: {e.strerror}") from e
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise MapError(f"{what} {path.name} is not a regular file")
        if st.st_size > limit:
            raise MapError(f"{what} {path.name} is {st.st_size} bytes, over the {limit} allowed")
        with os.fdopen(os.dup(fd), "rb") as f:
            data = f.read((limit if head is None else head) + 1)
    finally:
        os.close(fd)
    if head is None and len(data) > limit:  # it grew since the fstat
        raise MapError(f"{what} {path.name} is over the {limit} bytes allowed")
    return data, st.st_size


def _pgm_header(data: bytes) -> tuple[int, int, int, int]:
    """(width, height, maxval, offset of the pixels) of a binary PGM, from its first
    bytes (at most ``MAX_PGM_HEADER_BYTES``)."""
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
        if j == i or j - i > 12:
            raise MapError("the image header is truncated or garbled")
        tokens.append(data[i:j])
        i = j
    if tokens[0] != b"P5":
        raise MapError("the image is not a binary PGM (P5)")
    try:
        w, h, maxval = (int(t) for t in tokens[1:])
    except ValueError as e:
        raise MapError("the image header is not numeric") from e
    if not (w > 0 and h > 0 and 0 < maxval < 256):
        raise MapError(f"unsupported image: {w} x {h}, maxval {maxval}")
    if i >= len(data):
        raise MapError("the image header is truncated")
    return w, h, maxval, i + 1


def _number(yml: str, meta: dict[str, Any], key: str, default: float | None = None) -> float:
    v = meta.get(key, default)
    if isinstance(v, str) and len(v) < 40:  # YAML 1.1 reads 1e-3 (no dot) as text
        try:
            return _number(yml, {key: float(v)}, key)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MapError(f"{yml}: {key} must be a number, got {v!r}")
    f = float(v)
    if not math.isfinite(f):
        raise MapError(f"{yml}: {key} must be finite, got {v!r}")
    return f


@dataclass(frozen=True)
class MapMeta:
    """A map_server YAML's fields, each checked for its type and range."""

    image: str
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float

    @classmethod
    def parse(cls, yml: str, meta: dict[str, Any]) -> MapMeta:
        image = meta.get("image")
        if not isinstance(image, str) or not image or len(image) > 255 or "\0" in image:
            raise MapError(f"{yml}: image must be a file name, got {image!r}")
        mode = meta.get("mode", "trinary")
        if mode != "trinary":
            raise MapError(f"{yml}: mode must be trinary (the only one read), got {mode!r}")
        res = _number(yml, meta, "resolution")
        if not MIN_RESOLUTION <= res <= MAX_RESOLUTION:
            raise MapError(f"{yml}: resolution {res!r} m/cell is outside the limit ({RULE})")
        origin = meta.get("origin")
        if not (isinstance(origin, list) and len(origin) == 3):
            raise MapError(f"{yml}: origin must be [x, y, yaw], got {origin!r}")
        o = tuple(_number(yml, {"origin": v}, "origin") for v in origin)
        if max(abs(o[0]), abs(o[1])) > MAX_ORIGIN_M:
            raise MapError(f"{yml}: origin must be within {MAX_ORIGIN_M:g} m, got {origin!r}")
        negate = meta.get("negate", 0)
        if negate not in (0, 1) or isinstance(negate, float):
            raise MapError(f"{yml}: negate must be 0 or 1, got {negate!r}")
        occ_t = _number(yml, meta, "occupied_thresh", OCCUPIED_THRESH)
        free_t = _number(yml, meta, "free_thresh", FREE_THRESH)
        if not 0.0 <= free_t <= occ_t <= 1.0:
            raise MapError(f"{yml}: thresholds must be 0 <= free_thresh <= occupied_thresh <= 1")
        return cls(image, res, (o[0], o[1], o[2]), bool(negate), occ_t, free_t)


class MapStore:
    """The maps in ``folder`` (created if missing). ``tidy`` removes what a save killed
    midway left; a reader beside the owner (the estimators' process) passes False."""

    def __init__(self, folder: Path, tidy: bool = True) -> None:
        self.folder = Path(folder).absolute()
        self.folder.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        for leftover in self.folder.glob(".saving-*") if tidy else ():
            shutil.rmtree(leftover, ignore_errors=True)

    def _paths(self, name: str) -> tuple[Path, Path]:
        check_map_name("map_name", name)
        return self.folder / f"{name}.yaml", self.folder / f"{name}.pgm"

    def names(self) -> list[str]:
        """The complete maps, sorted: each YAML checked, and its image's header and
        length (never its cells), so listing a folder costs a few kB a map."""
        out = []
        for p in sorted(self.folder.glob("*.yaml")):
            try:
                self._paths(p.stem)
                self._open(p.stem, cells=False)
            except (CommandError, MapError, OSError):
                continue
            out.append(p.stem)
        return out

    def exists(self, name: str) -> bool:
        try:
            self._open(name, cells=False)
        except MapError:
            return False
        return True

    def path(self, name: str) -> Path:
        return self._paths(name)[0]

    def _meta(self, yml: Path) -> MapMeta:
        try:
            text = _read_capped(yml, MAX_YAML_BYTES, "the map file")[0].decode()
            meta = yaml.load(text, Loader=_NoAliases)
        except FileNotFoundError as e:
            raise MapError(f"no map named {yml.stem!r} in {self.folder}") from e
        except (yaml.YAMLError, UnicodeDecodeError, RecursionError) as e:
            raise MapError(f"{yml.name} is not readable YAML: {e}") from e
        if not isinstance(meta, dict):
            raise MapError(f"{yml.name} is not a map_server YAML file")
        return MapMeta.parse(yml.name, meta)

    def _open(self, name: str, cells: bool) -> GridMap | None:
        yml, _ = self._paths(name)
        meta = self._meta(yml)
        img = (yml.parent / meta.image).resolve()
        if img.parent != self.folder.resolve():
            raise MapError(f"{yml.name} names an image outside the map folder")
        try:
            head, size = _read_capped(
                img, MAX_PGM_BYTES, "the image", None if cells else MAX_PGM_HEADER_BYTES
            )
            if cells:
                size = len(head)
        except FileNotFoundError as e:
            raise MapError(f"the image {meta.image} of {name!r} is missing") from e
        except OSError as e:
            raise MapError(f"the image {meta.image} of {name!r} cannot be read: {e}") from e
        w, h, maxval, off = _pgm_header(head[:MAX_PGM_HEADER_BYTES])
        problem = size_problem(w, h, meta.resolution)
        if problem:
            raise MapError(f"{yml.name}: {problem}")
        if size - off != w * h:
            raise MapError(f"the image {meta.image} is incomplete ({size - off} of {w * h} bytes)")
        if not cells:
            return None
        shade = np.flipud(np.frombuffer(head, np.uint8, w * h, off).reshape(h, w)) / maxval
        p = shade if meta.negate else 1.0 - shade
        grid = np.full((h, w), UNKNOWN, np.int8)
        grid[p > meta.occupied_thresh] = OCCUPIED
        grid[p < meta.free_thresh] = FREE
        try:
            return GridMap(grid, meta.resolution, meta.origin)
        except ValueError as e:
            raise MapError(f"{yml.name}: {e}") from e

    def load(self, name: str) -> GridMap:
        """The map ``name``, its files checked (sizes first, then every field) before
        its cells are read; :class:`MapError` says what is wrong."""
        grid = self._open(name, cells=True)
        assert grid is not None
        return grid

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
