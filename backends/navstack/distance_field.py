"""The distance from any point of a map to its nearest obstacle, and its gradient.

Built once per map with scipy's exact Euclidean distance transform
(``scipy.ndimage.distance_transform_edt``) on the occupied cells, clipped at
``max_distance``; read by bilinear interpolation between cell centres, whose exact
derivative is the gradient. It is the
likelihood field of Thrun et al. (Probabilistic Robotics 6.4) that the particle filter
scores beams with, ``p(z) = z_hit exp(-d^2 / 2 sigma^2) + z_rand``, and the cost the scan
matcher minimises, ``sum_i d(T p_i)^2``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

F64 = NDArray[np.float64]


class DistanceField:
    """``occupied[row, col]`` with row 0 at ``origin``'s y, ``resolution`` m/cell; with
    ``surface`` distances are signed, to the occupied cells' faces (where a beam that
    hits a wall ends), negative inside."""

    def __init__(
        self,
        occupied: NDArray[np.bool_],
        resolution: float,
        origin: tuple[float, float],
        max_distance: float = 1.0,
        surface: bool = False,
    ) -> None:
        if occupied.ndim != 2:
            raise ValueError(f"occupied must be 2D, got shape {occupied.shape}")
        if max_distance <= 0:
            raise ValueError(f"max_distance must be > 0, got {max_distance}")
        self.resolution = float(resolution)
        self.origin = np.asarray(origin, np.float64)
        self.max_distance = float(max_distance)
        if occupied.any():
            d = ndimage.distance_transform_edt(~occupied) * self.resolution
        else:
            d = np.full(occupied.shape, max_distance)
        if surface and occupied.any() and not occupied.all():
            # signed, from the occupied cells' faces: half a cell less outside, negative
            # inside, so the zero of the interpolated field lies on the face
            inside = ndimage.distance_transform_edt(occupied) * self.resolution
            d = np.where(occupied, 0.5 * self.resolution - inside, d - 0.5 * self.resolution)
        self.dist = np.clip(d, -max_distance, max_distance).astype(np.float64)
        self.h, self.w = self.dist.shape

    def lookup(self, pts: F64, gradient: bool = False) -> tuple[F64, F64 | None]:
        """Distances (N,) at points (N, 2) in the map frame (``max_distance`` outside the
        map) and, with ``gradient``, their gradients (N, 2)."""
        u = (pts[..., 0] - self.origin[0]) / self.resolution - 0.5
        v = (pts[..., 1] - self.origin[1]) / self.resolution - 0.5
        inside = (u >= 0) & (u < self.w - 1) & (v >= 0) & (v < self.h - 1)
        u = np.where(inside, u, 0.0)
        v = np.where(inside, v, 0.0)
        c0 = u.astype(np.intp)
        r0 = v.astype(np.intp)
        fu, fv = u - c0, v - r0
        w00, w01 = (1 - fu) * (1 - fv), fu * (1 - fv)
        w10, w11 = (1 - fu) * fv, fu * fv

        def interp(a: F64) -> F64:
            out: F64 = (
                a[r0, c0] * w00
                + a[r0, c0 + 1] * w01
                + a[r0 + 1, c0] * w10
                + a[r0 + 1, c0 + 1] * w11
            )
            return out

        d = np.where(inside, interp(self.dist), self.max_distance)
        if not gradient:
            return d, None
        # the exact derivative of the bilinear interpolant
        a = self.dist
        a00, a01, a10, a11 = a[r0, c0], a[r0, c0 + 1], a[r0 + 1, c0], a[r0 + 1, c0 + 1]
        du = (a01 - a00) * (1 - fv) + (a11 - a10) * fv
        dv = (a10 - a00) * (1 - fu) + (a11 - a01) * fu
        g = np.stack([du, dv], -1) / self.resolution
        g[~inside] = 0.0
        return d, g

    def nearest(self, pts: F64) -> F64:
        """Distances at the nearest cell centre (cheaper than :meth:`lookup`)."""
        c = np.floor((pts[..., 0] - self.origin[0]) / self.resolution).astype(np.intp)
        r = np.floor((pts[..., 1] - self.origin[1]) / self.resolution).astype(np.intp)
        inside = (c >= 0) & (c < self.w) & (r >= 0) & (r < self.h)
        out = np.full(c.shape, self.max_distance)
        out[inside] = self.dist[r[inside], c[inside]]
        return out
