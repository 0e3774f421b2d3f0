"""The log-odds occupancy grid that mapping builds.

Each cell holds ``l = log(p / (1 - p))``; a beam from the sensor at ``o`` to its return
at ``e`` lowers the cells it passes through by ``L_FREE`` and raises the cell of ``e`` by
``L_OCC`` (the inverse sensor model of Thrun et al., Probabilistic Robotics 9.2), each
clamped to [-L_MAX, L_MAX]; one scan touches a cell once. The grid is a fixed square
around the start, ``size`` metres across; it is cut to what was seen when exported.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import NDArray

from .map_limits import MAX_RESOLUTION, MAX_SIDE_M, MIN_RESOLUTION
from .map_store import FREE, OCCUPIED, UNKNOWN, GridMap
from .se2 import Pose2, transform

L_OCC: Final = 0.9
L_FREE: Final = 0.4
L_MAX: Final = 6.0
L_OCCUPIED_AT: Final = 0.6  # exported as occupied above this (p > 0.65)
L_FREE_AT: Final = -0.6


class OccupancyGrid:
    def __init__(self, resolution: float = 0.05, size: float = 40.0) -> None:
        if not MIN_RESOLUTION <= resolution <= MAX_RESOLUTION:
            raise ValueError(
                f"resolution must be in [{MIN_RESOLUTION}, {MAX_RESOLUTION}] m/cell, "
                f"got {resolution}"
            )
        if not 2.0 <= size <= MAX_SIDE_M + 1e-9:
            raise ValueError(f"size must be in [2, {MAX_SIDE_M:g}] m, got {size}")
        self.resolution = resolution
        self.n = math.ceil(size / resolution)
        self.origin = (-self.n * resolution / 2, -self.n * resolution / 2)
        self.logodds = np.zeros((self.n, self.n), np.float32)

    def clear(self) -> None:
        self.logodds[:] = 0.0

    def cell_of(self, pts: NDArray[np.float64]) -> NDArray[np.intp]:
        """(N, 2) integer (col, row) of points in the map frame."""
        rel = (pts - np.asarray(self.origin)) / self.resolution
        out: NDArray[np.intp] = np.floor(rel).astype(np.intp)
        return out

    def integrate(
        self,
        pose: Pose2,
        points: NDArray[np.float64],
        origin: tuple[float, float],
        mark_ends: bool = True,
    ) -> None:
        """Add one scan (``points`` and sensor ``origin`` in the base frame) seen from
        base ``pose``; with ``mark_ends=False`` the beams only clear (beams cut at a
        range limit: their ends are not returns)."""
        if len(points) == 0:
            return
        ends = transform(pose, points)
        o = transform(pose, np.array([origin], np.float64))[0]
        d = ends - o
        length = np.hypot(d[:, 0], d[:, 1])
        res = self.resolution
        steps = int(length.max() / (0.7 * res)) + 1
        frac = (
            np.arange(steps, dtype=np.float64)[None, :]
            * (0.7 * res)
            / np.maximum(length[:, None], 1e-9)
        )
        # points along each beam, short of the return's cell
        inside = frac < 1.0 - res / np.maximum(length[:, None], 1e-9)
        along = o[None, None, :] + frac[..., None] * d[:, None, :]
        free_flat = self._flat(self.cell_of(along[inside]))
        end_flat = self._flat(self.cell_of(ends))
        # boolean marks instead of np.unique: a cell is touched once per scan
        mark = np.zeros(self.logodds.size, np.bool_)
        mark[free_flat] = True
        mark[end_flat] = False
        flat = self.logodds.reshape(-1)
        free_u = np.flatnonzero(mark)
        flat[free_u] = np.maximum(flat[free_u] - L_FREE, -L_MAX)
        if not mark_ends:
            return
        mark[:] = False
        mark[end_flat] = True
        end_u = np.flatnonzero(mark)
        flat[end_u] = np.minimum(flat[end_u] + L_OCC, L_MAX)

    def _flat(self, cells: NDArray[np.intp]) -> NDArray[np.intp]:
        n = self.n
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < n) & (cells[:, 1] >= 0) & (cells[:, 1] < n)
        c = cells[ok]
        return c[:, 1] * self.n + c[:, 0]

    def occupied_mask(self) -> NDArray[np.bool_]:
        return self.logodds > L_OCCUPIED_AT

    def to_map(self, margin: float = 0.5) -> GridMap:
        """The trinary map of what was seen, with ``margin`` metres of unknown around it."""
        seen = np.abs(self.logodds) > 1e-6
        if not seen.any():
            raise ValueError("nothing has been mapped yet")
        rows = np.flatnonzero(seen.any(axis=1))
        cols = np.flatnonzero(seen.any(axis=0))
        m = round(margin / self.resolution)
        r0, r1 = max(rows[0] - m, 0), min(rows[-1] + m + 1, self.n)
        c0, c1 = max(cols[0] - m, 0), min(cols[-1] + m + 1, self.n)
        lo = self.logodds[r0:r1, c0:c1]
        cells = np.full(lo.shape, UNKNOWN, np.int8)
        cells[lo < L_FREE_AT] = FREE
        cells[lo > L_OCCUPIED_AT] = OCCUPIED
        ox = self.origin[0] + c0 * self.resolution
        oy = self.origin[1] + r0 * self.resolution
        return GridMap(cells, self.resolution, (float(ox), float(oy), 0.0))
