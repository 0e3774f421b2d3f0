"""Monte Carlo localization on a known map (AMCL's algorithm, on numpy arrays).

* Motion: the odometry motion model (Thrun et al., Probabilistic Robotics, table 5.6):
  the odometry step is split into rotation rot1, translation trans, rotation rot2, and
  each particle moves by them with Gaussian noise of variances
  ``a1 rot^2 + a2 trans^2`` (rotations) and ``a3 trans^2 + a4 (rot1^2 + rot2^2)``
  (translation), AMCL's ``alpha1..alpha4``. The filter updates only after the base has
  moved ``update_min_d`` or turned ``update_min_a`` (AMCL's parameters), so it does not
  over-converge while standing still.
* Measurement: the likelihood field (section 6.4) on the map's :class:`DistanceField`:
  each of ``max_beams`` beams of a scan (front and rear lidars alike) scores
  ``log(z_hit exp(-d^2 / 2 sigma_hit^2) + z_rand)``; a particle's weight is multiplied
  by ``exp(sum / beam_temperature)``, which tempers the beams' correlation.
* Resampling: low-variance resampling when the effective sample size falls below half
  the particles, to a count chosen by KLD-sampling (Fox 2003): ``n = (k - 1) / (2
  eps) (1 - 2/(9(k-1)) + sqrt(2/(9(k-1))) z)^3`` for ``k`` occupied histogram bins,
  between ``min_particles`` and ``max_particles``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .distance_field import F64, DistanceField
from .map_store import OCCUPIED, GridMap
from .se2 import Pose2, compose, relative, wrap


@dataclass
class FilterParams:
    min_particles: int = 200
    max_particles: int = 3000
    alpha1: float = 0.1  # rotation noise from rotation
    alpha2: float = 0.05  # rotation noise from translation
    alpha3: float = 0.1  # translation noise from translation
    alpha4: float = 0.05  # translation noise from rotation
    sigma_hit: float = 0.08  # m
    z_hit: float = 0.9
    z_rand: float = 0.1
    max_beams: int = 60  # per scan
    beam_temperature: float = 6.0
    update_min_d: float = 0.02  # m
    update_min_a: float = 0.02  # rad
    kld_err: float = 0.05
    kld_z: float = 2.33
    bin_xy: float = 0.1  # m
    bin_a: float = math.radians(10.0)

    def __post_init__(self) -> None:
        if not 1 <= self.min_particles <= self.max_particles:
            raise ValueError("need 1 <= min_particles <= max_particles")
        for n in ("alpha1", "alpha2", "alpha3", "alpha4", "z_rand"):
            if not getattr(self, n) >= 0:
                raise ValueError(f"{n} must be >= 0")
        for n in ("sigma_hit", "z_hit", "beam_temperature", "kld_err", "bin_xy", "bin_a"):
            if not getattr(self, n) > 0:
                raise ValueError(f"{n} must be > 0")


class ParticleFilter:
    def __init__(self, grid: GridMap, params: FilterParams | None = None, seed: int = 0) -> None:
        self.p = params or FilterParams()
        self.field = DistanceField(
            grid.cells == OCCUPIED, grid.resolution, grid.origin[:2], max_distance=2.0
        )
        self.rng = np.random.default_rng(seed)
        self.particles = np.zeros((self.p.max_particles, 3))
        self.weights = np.full(self.p.max_particles, 1.0 / self.p.max_particles)
        self._odom: Pose2 | None = None
        self._pending: Pose2 = (0.0, 0.0, 0.0)  # odometry since the last update
        self.updates = 0
        #: the last update's match (None: no beam to judge by)
        self.match: float | None = None

    # --- initialisation ---------------------------------------------------------------

    def initialize(self, pose: Pose2, covariance: F64) -> None:
        """Particles drawn from N(pose, covariance) (3x3 over x, y, theta)."""
        cov = np.asarray(covariance, np.float64) + np.diag([1e-6, 1e-6, 1e-8])
        n = self.p.max_particles
        self.particles = self.rng.multivariate_normal(np.asarray(pose), cov, size=n)
        self.particles[:, 2] = (self.particles[:, 2] + math.pi) % (2 * math.pi) - math.pi
        self.weights = np.full(n, 1.0 / n)
        self._pending = (0.0, 0.0, 0.0)

    # --- motion -----------------------------------------------------------------------

    def predict(self, odom: Pose2) -> bool:
        """Accumulate odometry; True when the filter moved enough for a measurement."""
        if self._odom is None:
            self._odom = odom
            return False
        step = relative(self._odom, odom)
        self._odom = odom
        self._pending = compose(self._pending, step)
        dx, dy, da = self._pending
        return math.hypot(dx, dy) >= self.p.update_min_d or abs(da) >= self.p.update_min_a

    def _move(self) -> None:
        dx, dy, da = self._pending
        self._pending = (0.0, 0.0, 0.0)
        trans = math.hypot(dx, dy)
        rot1 = math.atan2(dy, dx) if trans > 1e-3 else 0.0
        if trans > 1e-3 and abs(wrap(rot1 - math.pi)) < math.pi / 2 and abs(rot1) > math.pi / 2:
            # driving backwards: model it as a reverse translation, not a half turn
            rot1 = wrap(rot1 - math.pi)
            trans = -trans
        rot2 = wrap(da - rot1)
        a = self.p
        n = len(self.particles)
        r1 = rot1 - self.rng.normal(0, 1, n) * math.sqrt(a.alpha1 * rot1**2 + a.alpha2 * trans**2)
        tr = trans - self.rng.normal(0, 1, n) * math.sqrt(
            a.alpha3 * trans**2 + a.alpha4 * (rot1**2 + rot2**2)
        )
        r2 = rot2 - self.rng.normal(0, 1, n) * math.sqrt(a.alpha1 * rot2**2 + a.alpha2 * trans**2)
        th = self.particles[:, 2]
        self.particles[:, 0] += tr * np.cos(th + r1)
        self.particles[:, 1] += tr * np.sin(th + r1)
        self.particles[:, 2] = (th + r1 + r2 + math.pi) % (2 * math.pi) - math.pi

    # --- measurement ------------------------------------------------------------------

    def update(self, points: F64, force: bool = False, match_d: float = 0.15) -> bool:
        """Weigh by one scan's points (N, 2, in base_footprint), after moving the
        particles by the odometry pending; skipped (False) when the base has not moved
        enough, unless ``force``. :attr:`match` is then the share of the beams that end
        within ``match_d`` of the map's obstacles, averaged over the particles by their
        new weights (:mod:`.localization_health`)."""
        dx, dy, da = self._pending
        if not force and math.hypot(dx, dy) < self.p.update_min_d and abs(da) < self.p.update_min_a:
            return False
        self._move()
        if len(points) == 0:
            self.match = None
            return True
        d = self._distances(points)
        a = self.p
        ll = np.log(a.z_hit * np.exp(-(d * d) / (2 * a.sigma_hit**2)) + a.z_rand).sum(axis=1)
        logw = np.log(np.maximum(self.weights, 1e-300)) + ll / a.beam_temperature
        logw -= logw.max()
        w = np.exp(logw)
        self.weights = w / w.sum()
        self.match = float(self.weights @ (d < match_d).mean(axis=1))
        self.updates += 1
        if 1.0 / np.sum(self.weights**2) < len(self.weights) / 2:
            self._resample()
        return True

    def match_of(self, points: F64, match_d: float = 0.15) -> float | None:
        """The share of ``points``' beams that end within ``match_d`` of the map's
        obstacles, averaged over the particles by weight, the filter left as it is
        (None: no beam)."""
        if len(points) == 0:
            return None
        d = self._distances(points)
        return float(self.weights @ (d < match_d).mean(axis=1))

    def _distances(self, points: F64) -> F64:
        """Each particle's distance from each beam's end to the nearest obstacle."""
        if len(points) > self.p.max_beams:
            points = points[
                np.linspace(0, len(points) - 1, self.p.max_beams).round().astype(np.intp)
            ]
        P = self.particles
        c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
        gx = P[:, 0:1] + c * points[None, :, 0] - s * points[None, :, 1]
        gy = P[:, 1:2] + s * points[None, :, 0] + c * points[None, :, 1]
        d: F64 = self.field.lookup(np.stack([gx, gy], -1))[0]
        return d

    def _kld_count(self) -> int:
        a = self.p
        bins = np.floor(self.particles / np.array([a.bin_xy, a.bin_xy, a.bin_a])).astype(np.int64)
        k = len(np.unique(bins, axis=0))
        if k <= 1:
            return a.min_particles
        b = 2.0 / (9.0 * (k - 1))
        n = (k - 1) / (2 * a.kld_err) * (1 - b + math.sqrt(b) * a.kld_z) ** 3
        return int(min(max(n, a.min_particles), a.max_particles))

    def _resample(self) -> None:
        n_new = self._kld_count()
        cum = np.cumsum(self.weights)
        cum[-1] = 1.0
        u = (self.rng.random() + np.arange(n_new)) / n_new
        idx = np.searchsorted(cum, u)
        self.particles = self.particles[idx].copy()
        self.weights = np.full(n_new, 1.0 / n_new)

    # --- estimate ---------------------------------------------------------------------

    def estimate(self) -> tuple[Pose2, F64]:
        """The weighted mean pose (circular mean for theta) and its 3x3 covariance."""
        w = self.weights
        P = self.particles
        th = math.atan2(float(w @ np.sin(P[:, 2])), float(w @ np.cos(P[:, 2])))
        mean = np.array([w @ P[:, 0], w @ P[:, 1], th])
        dev = P - mean
        dev[:, 2] = (dev[:, 2] + math.pi) % (2 * math.pi) - math.pi
        cov = (dev * w[:, None]).T @ dev
        return (float(mean[0]), float(mean[1]), float(th)), cov
