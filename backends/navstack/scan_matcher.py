"""Scan-to-map matching: a correlative search, then Gauss-Newton on the distance field.

The search (Olson, "Real-time correlative scan matching", ICRA 2009, as Karto and
slam_toolbox do it) scores every pose of a grid of translations and rotations around the
guess by ``mean_i exp(-d(T p_i)^2 / 2 sigma^2)`` on the map's distance field, which
escapes the local minima of the odometry's guess. The best pose is then refined by
Gauss-Newton on ``E(T) = sum_i rho(d(T p_i))^2`` (a Huber weight rho, zero beyond
``outlier`` cells: a return from a wall not mapped yet must not pull), with the
Jacobian ``dd/dT = grad d . [I, R' p_i]``, to sub-cell accuracy (Hector SLAM's step).
``small_gicp`` was considered: it registers 3D clouds, and planar scans give it
degenerate covariances, so the 2D matcher here is the better fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .distance_field import F64, DistanceField
from .se2 import Pose2, transform, wrap

SIGMA_D = 0.02  # m: a return's distance to the map's surface, noise and cells together
CORRELATION = 10.0  # neighbouring returns are not independent


@dataclass(frozen=True)
class Match:
    pose: Pose2
    score: float  # the fraction of points within 1.5 cells of an obstacle
    information: F64  # 3x3, (x, y, theta), from the Gauss-Newton Hessian


class ScanMatcher:
    def __init__(
        self,
        linear_window: float = 0.2,
        angular_window: float = 0.15,
        linear_step: float = 0.025,
        angular_step: float = math.radians(1.0),
        sigma: float = 0.05,
        points: int = 150,
        iterations: int = 12,
        outlier: float = 3.0,
    ) -> None:
        for name, v in (
            ("linear_window", linear_window),
            ("angular_window", angular_window),
            ("linear_step", linear_step),
            ("angular_step", angular_step),
            ("sigma", sigma),
        ):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")
        if linear_step <= 0 or angular_step <= 0 or sigma <= 0:
            raise ValueError("linear_step, angular_step and sigma must be > 0")
        self.linear_window = linear_window
        self.angular_window = angular_window
        self.linear_step = linear_step
        self.angular_step = angular_step
        self.sigma = sigma
        self.points = points
        self.iterations = iterations
        self.outlier = outlier  # cells: points farther from the map are ignored

    def search(
        self,
        field: DistanceField,
        pts: F64,
        guess: Pose2,
        linear_window: float | None = None,
        angular_window: float | None = None,
    ) -> tuple[Pose2, float]:
        """The best pose on the search grid and its correlation score in [0, 1]."""
        lw = self.linear_window if linear_window is None else linear_window
        aw = self.angular_window if angular_window is None else angular_window
        if len(pts) > self.points:
            pts = pts[np.linspace(0, len(pts) - 1, self.points).round().astype(np.intp)]
        na = round(aw / self.angular_step)
        nl = round(lw / self.linear_step)
        offs = np.arange(-nl, nl + 1) * self.linear_step
        dx, dy = np.meshgrid(offs, offs, indexing="ij")
        dxy = np.stack([dx.ravel(), dy.ravel()], 1)  # (M, 2)
        k = -0.5 / self.sigma**2
        best = (-1.0, guess)
        for ia in range(-na, na + 1):
            th = guess[2] + ia * self.angular_step
            base = transform((guess[0], guess[1], th), pts)  # (N, 2)
            cand = base[None, :, :] + dxy[:, None, :]  # (M, N, 2)
            d = field.nearest(cand)
            s = np.exp(k * d * d).mean(axis=1)
            # a mild prior towards the guess breaks ties on symmetric scenes
            s = s * (1.0 - 0.05 * (np.hypot(dxy[:, 0], dxy[:, 1]) / max(lw, 1e-9)))
            s = s * (1.0 - 0.05 * abs(ia) / max(na, 1))
            j = int(np.argmax(s))
            if s[j] > best[0]:
                best = (float(s[j]), (guess[0] + dxy[j, 0], guess[1] + dxy[j, 1], th))
        return best[1], best[0]

    def refine(
        self,
        field: DistanceField,
        pts: F64,
        guess: Pose2,
        prior: tuple[float, float] | None = None,
    ) -> Match:
        """Gauss-Newton from ``guess``, on at most ``2 * points`` of the points. With
        ``prior`` = (sigma_xy m, sigma_theta rad) the guess is also a measurement, so a
        direction the scan does not constrain (a corridor) stays at the guess."""
        if len(pts) > 2 * self.points:
            pts = pts[np.linspace(0, len(pts) - 1, 2 * self.points).round().astype(np.intp)]
        x = np.array(guess, np.float64)
        huber = 2.0 * field.resolution
        H = np.eye(3)
        for _ in range(self.iterations):
            c, s = math.cos(x[2]), math.sin(x[2])
            q = transform((x[0], x[1], x[2]), pts)
            d, g = field.lookup(q, gradient=True)
            assert g is not None
            # d(Rp)/dtheta = (-s px - c py, c px - s py)
            jt = g[:, 0] * (-s * pts[:, 0] - c * pts[:, 1]) + g[:, 1] * (
                c * pts[:, 0] - s * pts[:, 1]
            )
            J = np.stack([g[:, 0], g[:, 1], jt], 1)
            ad = np.abs(d)
            w = np.where(ad <= huber, 1.0, huber / np.maximum(ad, 1e-9))
            # far from anything mapped (a wall not seen before): no pull at all
            w = np.where(ad >= self.outlier * field.resolution, 0.0, w)
            # residuals of sigma_d, correlated: one point in ``CORRELATION`` counts
            k = 1.0 / (SIGMA_D**2 * CORRELATION)
            H = k * (J * w[:, None]).T @ J + np.diag([1e-6, 1e-6, 1e-6])
            b = k * (J * w[:, None]).T @ d
            if prior is not None:
                P = np.diag([prior[0] ** -2, prior[0] ** -2, prior[1] ** -2])
                dx = x - np.asarray(guess)
                dx[2] = wrap(float(dx[2]))
                H = H + P
                b = b + P @ dx
            step = -np.linalg.solve(H, b)
            step[:2] = np.clip(step[:2], -field.resolution, field.resolution)
            step[2] = float(np.clip(step[2], -0.02, 0.02))
            x += step
            if np.abs(step[:2]).max() < 1e-4 and abs(step[2]) < 1e-4:
                break
        x[2] = wrap(float(x[2]))
        d, _ = field.lookup(transform((x[0], x[1], x[2]), pts))
        score = float(np.mean(np.abs(d) < 1.5 * field.resolution)) if len(d) else 0.0
        return Match((float(x[0]), float(x[1]), float(x[2])), score, H)

    def match(
        self,
        field: DistanceField,
        pts: F64,
        guess: Pose2,
        linear_window: float | None = None,
        angular_window: float | None = None,
        accept: float = 0.8,
        prior: tuple[float, float] | None = None,
    ) -> Match:
        """Refine from ``guess``; when that fits badly (score below ``accept``), search
        around ``guess`` first and refine the best pose of the search."""
        m = self.refine(field, pts, guess, prior)
        if m.score >= accept:
            return m
        coarse, _ = self.search(field, pts, guess, linear_window, angular_window)
        m2 = self.refine(field, pts, coarse, prior)
        return m2 if m2.score > m.score else m
