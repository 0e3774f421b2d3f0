"""The per-feature statistics LeRobot keeps (``meta/stats.json`` and the ``stats/...``
columns of ``meta/episodes/``), computed as ``lerobot.datasets.compute_stats`` does.

Each feature has ``min``, ``max``, ``mean``, ``std`` (per entry), ``count`` (frames,
as a one-element list) and the quantiles ``q01 q10 q50 q90 q99``. Images are reduced
per channel over sampled, downsampled frames and scaled to [0, 1], giving shape
(3, 1, 1). The dataset's statistics aggregate the episodes' like
``aggregate_feature_stats``: means and variances weighted by count, the lower
quantiles' minimum and the upper ones' maximum (a bound, as LeRobot notes).
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

#: LeRobot's DEFAULT_QUANTILES and their keys.
QUANTILES: Final = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS: Final = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)
#: A sampled image is downsampled (by an integer stride) to about this many pixels a side.
IMAGE_SIDE: Final = 150

Stats = dict[str, npt.NDArray[np.float64]]


def feature_stats(values: npt.NDArray[np.generic]) -> Stats:
    """Statistics of ``values`` (frames x entries, or frames) over the frames."""
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.shape[0] == 0:
        raise ValueError("statistics need at least one frame")
    out: Stats = {
        "min": a.min(axis=0),
        "max": a.max(axis=0),
        "mean": a.mean(axis=0),
        "std": a.std(axis=0),
        "count": np.array([a.shape[0]], dtype=np.float64),
    }
    for q, key in zip(QUANTILES, QUANTILE_KEYS, strict=True):
        out[key] = np.quantile(a, q, axis=0)
    return out


def downsample(rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """``rgb`` (H x W x 3) by an integer stride to about :data:`IMAGE_SIDE` a side."""
    stride = max(1, min(rgb.shape[0], rgb.shape[1]) // IMAGE_SIDE)
    return rgb[::stride, ::stride]


def image_stats(samples: list[npt.NDArray[np.uint8]]) -> Stats:
    """Per-channel statistics of sampled frames (each H x W x 3), in [0, 1], (3, 1, 1)."""
    if not samples:
        raise ValueError("image statistics need at least one frame")
    a = np.stack(samples).astype(np.float64) / 255.0  # N x H x W x 3
    per_channel = a.reshape(-1, 3)
    s = feature_stats(per_channel)
    out: Stats = {k: v.reshape(3, 1, 1) for k, v in s.items() if k != "count"}
    out["count"] = np.array([len(samples)], dtype=np.float64)
    return out


def aggregate(episodes: list[Stats]) -> Stats:
    """The dataset's statistics from its episodes' (``aggregate_feature_stats``)."""
    if not episodes:
        raise ValueError("aggregate needs at least one episode's statistics")
    means = np.stack([s["mean"] for s in episodes])
    variances = np.stack([s["std"] ** 2 for s in episodes])
    counts = np.stack([s["count"] for s in episodes])
    total = counts.sum(axis=0)
    w = counts.reshape(counts.shape[0], *([1] * (means.ndim - 1)))
    mean = (means * w).sum(axis=0) / total.reshape(*([1] * (means.ndim - 1)))
    var = ((variances + (means - mean) ** 2) * w).sum(axis=0) / total.reshape(
        *([1] * (means.ndim - 1))
    )
    out: Stats = {
        "min": np.min(np.stack([s["min"] for s in episodes]), axis=0),
        "max": np.max(np.stack([s["max"] for s in episodes]), axis=0),
        "mean": mean,
        "std": np.sqrt(var),
        "count": total,
    }
    for key in QUANTILE_KEYS:
        q = np.stack([s[key] for s in episodes])
        out[key] = q.min(axis=0) if int(key[1:]) <= 50 else q.max(axis=0)
    return out
