"""Finding the charging dock in the front lidar's scan: a box standing out from what is
behind it.

The dock's face is a straight segment DOCK_WIDTH wide, with nothing just beside it at
its own depth: beyond each end the scan either has no return or lies behind the face's
line (the wall the dock stands against, or the dock's own side). :func:`find_dock`

1. splits the scan (beams in order) where consecutive returns are more than
   ``BREAK`` apart;
2. in each piece, fits lines by sequential RANSAC (``skimage.measure.ransac`` with
   ``LineModelND``; the inliers of a line are taken out and the rest fitted again, so
   the dock's face is found beside its side face and the wall it stands against, all
   one piece) and splits each line's inliers where MAX_GAP beams have none;
3. keeps the runs as wide as the dock (within ``WIDTH_TOL``; a run's width is the
   extent of its points along the line, a beam's spacing short of the true width at
   most) whose neighbours beyond both ends are behind the line or absent;
4. returns the one nearest the expected place (or nearest straight ahead), as a
   :class:`Dock`: the face's centre and its outward normal, in ``base_footprint``.

Its accuracy: the centre to a few millimetres along the normal (a line through ~50
returns of 1 cm noise) and to half a beam's spacing sideways (4 mm at 1 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray
from skimage.measure import LineModelND, ransac

from .se2 import Pose2

DOCK_WIDTH: Final = 0.5  # m, the dock's face (backends/sim/world.py DOCK_HALF)
WIDTH_TOL: Final = 0.08
BREAK: Final = 0.1  # m between consecutive returns that splits the scan
MAX_GAP: Final = 3  # beams without a return (or off the line) inside one face
INLIER: Final = 0.04  # m from the line (the lidar's noise is 1 cm)
MIN_POINTS: Final = 8
MAX_LINES: Final = 4  # lines fitted in one piece
MAX_RANGE: Final = 3.0  # m: the dock is looked for this close


@dataclass(frozen=True)
class Dock:
    """The dock's face seen from the base: ``centre`` (x, y) and ``normal`` (unit, out of
    the face, towards the robot) in ``base_footprint``; ``width`` as measured, and the
    line fit's RMS residual."""

    centre: tuple[float, float]
    normal: tuple[float, float]
    width: float
    rms: float

    def distance_from(self, origin: tuple[float, float]) -> float:
        """From ``origin`` (the front lidar, say) to the face's centre."""
        return math.dist(origin, self.centre)

    def bearing(self) -> float:
        """The centre's direction from base_footprint, rad (0: straight ahead)."""
        return math.atan2(self.centre[1], self.centre[0])

    def docked_pose(self, reach: float, backwards: bool = False) -> Pose2:
        """The base's pose (in ``base_footprint`` now) with its centre ``reach`` m from
        the face's centre along the normal, facing the dock (``backwards``: its back to
        the dock)."""
        nx, ny = self.normal
        return (
            self.centre[0] + reach * nx,
            self.centre[1] + reach * ny,
            math.atan2(ny, nx) if backwards else math.atan2(-ny, -nx),
        )


def _groups(idx: NDArray[np.intp], gap: int) -> list[NDArray[np.intp]]:
    """``idx`` (sorted beam indices) split where consecutive ones are more than ``gap``
    beams apart."""
    if len(idx) == 0:
        return []
    cut = np.flatnonzero(np.diff(idx) > gap) + 1
    return list(np.split(idx, cut))


def find_dock(
    ranges: NDArray[np.float64],
    angles: NDArray[np.float64],
    mount: Pose2,
    expected: tuple[float, float] | None = None,
    rng: int = 0,
) -> Dock | None:
    """The dock in one scan (``ranges`` at ``angles`` in the sensor frame, the sensor at
    ``mount`` in ``base_footprint``), or None (see the module)."""
    r = np.asarray(ranges, np.float64)
    ok = np.isfinite(r) & (r < MAX_RANGE) & (r > 0.0)
    c, s = math.cos(mount[2]), math.sin(mount[2])
    rr = np.where(ok, r, 0.0)
    lx, ly = rr * np.cos(angles), rr * np.sin(angles)
    pts = np.stack([mount[0] + c * lx - s * ly, mount[1] + s * lx + c * ly], axis=1)
    beams = np.flatnonzero(ok)
    if len(beams) < MIN_POINTS:
        return None
    # pieces: consecutive returns closer than BREAK (a missing beam or two is no break)
    jumps = np.linalg.norm(np.diff(pts[beams], axis=0), axis=1)
    cut = np.flatnonzero((jumps > BREAK) | (np.diff(beams) > MAX_GAP + 1)) + 1
    found: list[Dock] = []
    for piece in np.split(beams, cut):
        if len(piece) < MIN_POINTS:
            continue
        if np.linalg.norm(pts[piece[-1]] - pts[piece[0]]) < DOCK_WIDTH - WIDTH_TOL:
            continue
        left = piece
        for _ in range(MAX_LINES):  # the piece's lines, longest first (sequential RANSAC)
            if len(left) < MIN_POINTS:
                break
            model, inl = ransac(  # type: ignore[no-untyped-call]
                pts[left], LineModelND, 2, INLIER, max_trials=60, rng=rng
            )
            if model is None or inl is None or inl.sum() < MIN_POINTS:
                break
            # every return of the piece on this line (one an earlier line took too)
            on_line = piece[model.residuals(pts[piece]) < INLIER]
            for sel in _groups(on_line, MAX_GAP):
                if len(sel) >= MIN_POINTS:
                    dock = _face(pts, ok, sel)
                    if dock is not None:
                        found.append(dock)
            left = left[~inl]
    if not found:
        return None
    ref = np.array(expected if expected is not None else (1.0, 0.0))
    return min(found, key=lambda d: float(np.linalg.norm(np.array(d.centre) - ref)))


def _face(pts: NDArray[np.float64], ok: NDArray[np.bool_], sel: NDArray[np.intp]) -> Dock | None:
    p = pts[sel]
    mean = p.mean(axis=0)
    _, sv, vt = np.linalg.svd(p - mean, full_matrices=False)
    direction = vt[0]
    normal = np.array([-direction[1], direction[0]])
    if normal @ (-mean) < 0:
        normal = -normal  # out of the face, towards base_footprint
    t = (p - mean) @ direction
    lo, hi = float(t.min()), float(t.max())
    width = hi - lo
    if abs(width - DOCK_WIDTH) > WIDTH_TOL:
        return None
    # a box standing out: no return carries the face's line on past either end
    first, last = int(sel[0]), int(sel[-1])
    for ks in (range(first - 1, first - 8, -1), range(last + 1, last + 8)):
        for k in ks:
            if not (0 <= k < len(pts)) or not ok[k]:
                continue
            q = pts[k] - mean
            beyond = max(lo - q @ direction, q @ direction - hi)
            if abs(q @ normal) < INLIER and beyond < 0.15:
                return None
    centre = mean + direction * (hi + lo) / 2
    rms = float(sv[1] / math.sqrt(len(p))) if len(sv) > 1 else 0.0
    return Dock(
        (float(centre[0]), float(centre[1])), (float(normal[0]), float(normal[1])), width, rms
    )
