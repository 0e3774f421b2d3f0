"""The online tracker: Ruckig, in place, for joint_position targets, streams, holds and
stops.

Between queued motions the reference comes from here: each cycle one Ruckig update from
the reference's position, velocity and acceleration towards a target within the
(scaled) limits. A stop is a velocity-interface target of zero: the reference comes to
rest within the limits wherever it is. Allocated once (ruckig's loop: update in place).
"""

from __future__ import annotations

from typing import Final

import numpy as np
from ruckig import (
    ControlInterface,
    InputParameter,
    OutputParameter,
    Result,
    Ruckig,
    Synchronization,
)

from .limits import Limits
from .motions import Reference, Stream

#: a stream's target velocity is at most this share of the joint's velocity limit, so
#: the tracker keeps a margin to catch up with a frame that comes early
STREAM_VELOCITY_SHARE: Final = 0.8


class Tracker:
    """Tracks targets for the ``n`` joints of ``ref`` with period ``dt``."""

    def __init__(self, n: int, dt: float, ref: Reference) -> None:
        self.n = n
        self.ref = ref
        self.otg = Ruckig(n, dt)
        self.inp = InputParameter(n)
        # each joint tracks its own target as fast as it can: synchronising them would
        # slow every joint of a stream to the pace of the one with the most to do
        self.inp.synchronization = Synchronization.No
        self.out = OutputParameter(n)
        self.tracking = False
        self._vmax = np.ones(n)

    def set_limits(self, lim: Limits) -> None:
        inp = self.inp
        inp.max_velocity = lim.velocity.tolist()
        inp.max_acceleration = lim.acceleration.tolist()
        inp.max_jerk = lim.jerk.tolist()
        self._vmax = lim.velocity

    @property
    def stopping(self) -> bool:
        """Decelerating to rest (the velocity interface)."""
        return self.inp.control_interface == ControlInterface.Velocity

    def reset(self, lim: Limits, stop: bool) -> None:
        """Seed the tracker from the reference; ``stop`` decelerates to rest within the
        limits (velocity interface), otherwise hold the reference position."""
        inp, ref, n = self.inp, self.ref, self.n
        inp.current_position = ref.q.tolist()
        inp.current_velocity = ref.qd.tolist()
        inp.current_acceleration = ref.qdd.tolist()
        inp.target_velocity = [0.0] * n
        inp.target_acceleration = [0.0] * n
        if stop:
            inp.control_interface = ControlInterface.Velocity
        else:
            inp.control_interface = ControlInterface.Position
            inp.target_position = ref.q.tolist()
        self.set_limits(lim)
        self.tracking = stop or bool(np.any(np.abs(ref.qd) > 1e-9))

    def track_to(
        self, idx: np.ndarray, target: np.ndarray, velocity: np.ndarray | None = None
    ) -> None:
        """Track ``target`` for the joints ``idx``, arriving with ``velocity`` (a stream's
        own pace, so the tracker follows it without stopping at every frame)."""
        inp = self.inp
        if inp.control_interface != ControlInterface.Position:
            inp.control_interface = ControlInterface.Position
            inp.target_position = self.ref.q.tolist()
            inp.target_velocity = [0.0] * self.n
        tp = list(inp.target_position)
        tv = list(inp.target_velocity)
        vmax = self._vmax
        share = STREAM_VELOCITY_SHARE
        for k, j in enumerate(idx):
            tp[j] = float(target[k])
            v = 0.0 if velocity is None else float(velocity[k])
            tv[j] = max(-share * vmax[j], min(share * vmax[j], v))
        inp.target_position = tp
        inp.target_velocity = tv
        self.tracking = True

    def stream_target(self, s: Stream, t: float, target: np.ndarray, finished: bool) -> None:
        """A new frame. The tracker aims where the stream will be at its next frame,
        moving at the stream's velocity (both estimated from the frames and a running
        mean of their spacing), so the reference moves with the stream instead of
        stopping at every frame; the last frame is a target at rest."""
        vel = None
        if s.prev_target is not None and not finished:
            gap = t - s.prev_t  # frames arrive with jitter: pace them by a mean spacing
            if gap > 1e-6:
                s.period = gap if s.period <= 0 else 0.9 * s.period + 0.1 * min(gap, 3 * s.period)
            if s.period > 0:
                vel = (target - s.prev_target) / s.period
        s.prev_target, s.prev_t = target.copy(), t
        if vel is None:
            self.track_to(s.idx, target)
        else:
            self.track_to(s.idx, target + vel * s.period, vel)

    def step(self) -> Result:
        """One update: writes the reference; returns Ruckig's result."""
        res = self.otg.update(self.inp, self.out)
        self.out.pass_to_input(self.inp)
        ref = self.ref
        ref.q[:] = self.out.new_position
        ref.qd[:] = self.out.new_velocity
        ref.qdd[:] = self.out.new_acceleration
        return res

    def hold_current(self) -> None:
        """Reached a moving target and no newer frame came: stop there."""
        self.track_to(np.arange(self.n), np.asarray(self.inp.target_position))

    @property
    def moving_target(self) -> bool:
        return any(self.inp.target_velocity)

    def close(self) -> None:
        """Release the Ruckig objects (the tracker is not used after this)."""
        for name in ("otg", "inp", "out"):
            self.__dict__.pop(name, None)
        self.tracking = False

    def follow(self, q: np.ndarray) -> None:
        """Asleep: the tracker's start follows the joints (the brakes hold them)."""
        self.inp.current_position = q.tolist()
