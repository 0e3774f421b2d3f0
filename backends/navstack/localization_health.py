"""How far to trust localization: ``ok``, ``behind`` or ``lost``.

A particle filter always has an estimate. On a starved machine (scans dropped, the
filter updated seconds apart) or after a wrong relocalization that estimate can be
confidently wrong, and navigation would drive on it. Two signs, both cheap, decide:

* **The match**: the share of a scan's beams that end within ``match_d`` of an
  obstacle of the map, averaged over the particles by weight (the filter has each
  beam's distance to the nearest obstacle already). A localized robot in ``room``
  matches 0.8-0.95 of its beams; one 0.5 m off, under 0.3. Its exponential average
  ``m_k = (1 - a) m_{k-1} + a match_k`` (``a = smoothing``) falling below ``lost_below``
  is *lost*; it is *ok* again only above ``ok_above`` (hysteresis, so a doorway's
  sparse scans do not flap it).
* **The age**: the robot time since the estimators last took a scan while odometry went
  on. Over ``behind_s`` it is *behind* (the worker keeps only the newest scan of each
  lidar, so a starved estimator skips scans rather than queue them). The covariance
  grows over the skipped scans by itself: the filter's motion noise is in proportion to
  the odometry between two of its updates.

*Lost* outranks *behind*. A relocalization (the user's word on where the robot is)
starts the match over from trust (1.0): a wrong one is found lost within a few scans.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Health = Literal["ok", "behind", "lost"]


class HealthParamsError(ValueError):
    """A localization health parameter out of its range (the message names it)."""


@dataclass(frozen=True)
class HealthParams:
    #: m: a beam ending this close to an obstacle of the map matches it
    match_d: float = 0.15
    #: the weight of a new scan's match in the running average (0, 1]
    smoothing: float = 0.3
    #: running match below this: lost
    lost_below: float = 0.4
    #: running match above this (after lost): ok again
    ok_above: float = 0.6
    #: s of robot time without a scan taken, odometry going on: behind
    behind_s: float = 1.0

    def __post_init__(self) -> None:
        if not self.match_d > 0:
            raise HealthParamsError(f"match_d must be > 0 m, got {self.match_d}")
        if not 0 < self.smoothing <= 1:
            raise HealthParamsError(f"smoothing must be in (0, 1], got {self.smoothing}")
        if not 0 <= self.lost_below < self.ok_above <= 1:
            raise HealthParamsError(
                "lost_below and ok_above must satisfy 0 <= lost_below < ok_above <= 1, got "
                f"{self.lost_below} and {self.ok_above}"
            )
        if not self.behind_s > 0:
            raise HealthParamsError(f"behind_s must be > 0 s, got {self.behind_s}")


class LocalizationHealth:
    """The health of one localization run, fed by the estimators' scans and odometry."""

    def __init__(self, params: HealthParams | None = None) -> None:
        self.p = params or HealthParams()
        self.match = 1.0  # the running average
        self.lost = False
        self.last_scan = 0.0  # robot time of the last scan taken
        self.last_odom = 0.0

    def restart(self, t: float) -> None:
        """A (re)localization at robot time ``t``: trust the pose given, look again."""
        self.match, self.lost = 1.0, False
        self.last_scan = max(t, self.last_odom)

    def on_odom(self, t: float) -> None:
        self.last_odom = max(self.last_odom, t)

    def on_scan(self, t: float, match: float | None) -> None:
        """A scan taken at robot time ``t``; ``match`` its beams' share near the map at
        the estimate (None: the filter did not weigh it, the base had not moved)."""
        self.last_scan = max(self.last_scan, t)
        if match is None:
            return
        a = self.p.smoothing
        self.match = (1 - a) * self.match + a * float(match)
        if self.lost and self.match > self.p.ok_above:
            self.lost = False
        elif not self.lost and self.match < self.p.lost_below:
            self.lost = True

    def age(self) -> float:
        """Seconds of robot time since the last scan taken, odometry going on."""
        return max(0.0, self.last_odom - self.last_scan)

    @property
    def state(self) -> Health:
        if self.lost:
            return "lost"
        return "behind" if self.age() > self.p.behind_s else "ok"

    def reason(self) -> str:
        """What the state rests on, in words."""
        if self.lost:
            return (
                f"{self.match:.0%} of the lidar beams match the map (lost below "
                f"{self.p.lost_below:.0%}): the pose is not where the scans say"
            )
        if self.age() > self.p.behind_s:
            age = self.age()
            return f"no scan taken for {age:.1f} s of robot time: the estimators fall behind"
        return f"{self.match:.0%} of the lidar beams match the map"
