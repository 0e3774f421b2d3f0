"""The charging pose of each map, kept beside the map: ``NAME.charging.json`` in the map
folder.

A charging pose belongs to one map: the file names the map and carries a digest of its
grid (resolution, origin, cells), so a map removed and made again under the same name
does not inherit a charging pose that means nothing in it (it reads as "none saved").
The file is written atomically (a temporary file, fsync, rename: a crash leaves the old
pose or the new one) and read at each use, so it survives a restart. Map names are
checked by the interface's rule (letters, digits, underscore), so the file name cannot
leave the folder.

File: ``{"map": NAME, "grid": DIGEST, "pose": [x, y, yaw], "dock": [x, y, nx, ny],
"stamp": seconds}``: the base's pose in ``map`` and the dock's face (centre and outward
normal) in ``map`` as the front lidar saw it when the pose was saved.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

from gateway.supervisor import atomic_write
from schemas.navigation import check_map_name

from .map_store import GridMap
from .se2 import Pose2

log = logging.getLogger("robot_gateway.navstack")
SUFFIX = ".charging.json"


def grid_digest(grid: GridMap) -> str:
    h = hashlib.sha256()
    h.update(json.dumps([grid.resolution, list(grid.origin), grid.width, grid.height]).encode())
    h.update(grid.cells.tobytes())
    return h.hexdigest()[:32]


@dataclass(frozen=True)
class ChargingPose:
    map: str
    pose: Pose2
    dock: tuple[float, float, float, float]  # centre x, y and normal nx, ny, in map
    stamp: float

    def describe(self) -> str:
        x, y, yaw = self.pose
        return f"({x:.3f}, {y:.3f}, {math.degrees(yaw):.1f} deg) on map {self.map!r}"


class ChargingPoses:
    """The charging poses in one map folder."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def path(self, name: str) -> Path:
        check_map_name("map_name", name)
        p = self.folder / f"{name}{SUFFIX}"
        if p.parent != self.folder:  # the name rule makes this impossible; be sure
            raise ValueError(f"{name!r} leaves the map folder")
        return p

    def save(self, grid: GridMap, cp: ChargingPose) -> Path:
        values = [*cp.pose, *cp.dock, cp.stamp]
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"a charging pose must be finite, got {values}")
        doc = {
            "map": cp.map,
            "grid": grid_digest(grid),
            "pose": list(cp.pose),
            "dock": list(cp.dock),
            "stamp": cp.stamp,
        }
        p = self.path(cp.map)
        atomic_write(p, json.dumps(doc).encode())
        return p

    def load(self, name: str, grid: GridMap) -> ChargingPose | None:
        """The charging pose saved on map ``name`` (whose grid is ``grid``), or None."""
        p = self.path(name)
        try:
            doc = json.loads(p.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as e:
            log.warning("ignoring the unreadable charging pose %s: %s", p, e)
            return None
        try:
            if doc["map"] != name or doc["grid"] != grid_digest(grid):
                log.warning("ignoring %s: saved on another map of the name %r", p, name)
                return None
            x, y, yaw = (float(v) for v in doc["pose"])
            cx, cy, nx, ny = (float(v) for v in doc["dock"])
            stamp = float(doc["stamp"])
        except (KeyError, TypeError, ValueError) as e:
            log.warning("ignoring the malformed charging pose %s: %s", p, e)
            return None
        if not all(math.isfinite(v) for v in (x, y, yaw, cx, cy, nx, ny, stamp)):
            return None
        return ChargingPose(name, (x, y, yaw), (cx, cy, nx, ny), stamp)
