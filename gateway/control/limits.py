"""Joint limits and how SpeedRatio and SafeLevel scale them.

With speed ratio ``r`` and safety factor ``f = min(1, 1.25 - 0.5 * safe_level)``, the
planning limits are ``v = f r v_max``, ``a = f r^2 a_max``, ``j = f r^3 j_max``: a motion
planned with them takes ``1 / r`` times as long (time scales exactly for jerk-limited
profiles), and a stricter safety level (larger) is slower. Torque limits are ``f``
times the motors' limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class LimitError(ValueError):
    pass


@dataclass
class Limits:
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    effort: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.lower)
        for name in ("upper", "velocity", "acceleration", "jerk", "effort"):
            if len(getattr(self, name)) != n:
                raise LimitError(f"{name} has {len(getattr(self, name))} values, expected {n}")
        if np.any(self.lower >= self.upper):
            raise LimitError("lower limits must be below upper limits")
        for name in ("velocity", "acceleration", "jerk", "effort"):
            if np.any(getattr(self, name) <= 0):
                raise LimitError(f"{name} limits must be > 0")

    def scaled(self, speed_ratio: float, safe_level: float) -> Limits:
        if not 0.01 <= speed_ratio <= 1.0:
            raise LimitError(f"speed ratio {speed_ratio} out of [0.01, 1]")
        if not 0.1 <= safe_level <= 1.0:
            raise LimitError(f"safe level {safe_level} out of [0.1, 1]")
        f = safety_factor(safe_level)
        r = speed_ratio
        return Limits(
            self.lower,
            self.upper,
            self.velocity * f * r,
            self.acceleration * f * r * r,
            self.jerk * f * r**3,
            self.effort * f,
        )


def safety_factor(safe_level: float) -> float:
    return min(1.0, 1.25 - 0.5 * safe_level)


def clip(x: np.ndarray | float, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    """np.clip without its Python wrapper, which costs more than the work on the small
    arrays of the 1 kHz loop."""
    return np.minimum(np.maximum(x, lo), hi)
