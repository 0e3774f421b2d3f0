"""What a map may be: one limit for the map folder, the navigator and the mapper.

A map is refused when it is outside these, by :class:`~.map_store.GridMap` (so neither
the store loads it nor a save writes it) and by the obstacle layer the navigator lays
over it (:class:`~.occupancy_grid.OccupancyGrid`), with the same words: a map the folder
lists is a map the robot can navigate on. The side in cells is what bounds the cost:
the navigator's obstacle layer is a square of the map's longer side, so 2000 cells keep
it at 4 M cells (16 MB of float32), and ``/map`` at 4 MB of cells.

The files are capped before they are parsed: a map_server YAML is a few hundred bytes,
an image its header and one byte per cell.
"""

from __future__ import annotations

import math
from typing import Final

MIN_RESOLUTION: Final = 0.005  # m/cell
MAX_RESOLUTION: Final = 1.0
MAX_SIDE_M: Final = 200.0
MIN_SIDE_M: Final = 0.0  # a map may be one cell; the obstacle layer pads it to 2 m
MAX_SIDE_CELLS: Final = 2000
MAX_CELLS: Final = MAX_SIDE_CELLS * MAX_SIDE_CELLS
#: |origin| in metres: beyond it a map's cells are not representable to the centimetre
MAX_ORIGIN_M: Final = 1.0e6
MAX_YAML_BYTES: Final = 16 * 1024
MAX_PGM_HEADER_BYTES: Final = 1024
MAX_PGM_BYTES: Final = MAX_PGM_HEADER_BYTES + MAX_CELLS

RULE: Final = (
    f"resolution in [{MIN_RESOLUTION}, {MAX_RESOLUTION}] m/cell, each side at most "
    f"{MAX_SIDE_CELLS} cells and {MAX_SIDE_M:g} m"
)


def size_problem(width: int, height: int, resolution: float) -> str:
    """Why a map of ``width`` x ``height`` cells at ``resolution`` m/cell is refused
    ("" when it is within the limit)."""
    if not (isinstance(resolution, float | int) and math.isfinite(resolution)):
        return f"resolution must be a finite number, got {resolution!r}"
    if not MIN_RESOLUTION <= resolution <= MAX_RESOLUTION:
        return f"resolution {resolution!r} m/cell is outside the limit ({RULE})"
    if not (0 < width <= MAX_SIDE_CELLS and 0 < height <= MAX_SIDE_CELLS):
        return f"{width} x {height} cells is outside the limit ({RULE})"
    side = max(width, height) * resolution
    if side > MAX_SIDE_M + 1e-9:
        return f"{width} x {height} cells at {resolution} m is {side:g} m across ({RULE})"
    return ""
