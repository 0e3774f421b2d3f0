"""The command inbox, the loop's side: each command, by its type, applied in order at
the start of a cycle (:mod:`.commands` declares them; client threads post them after
their checks, in :mod:`.requests` and :mod:`.properties`)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Final

from schemas import JOINT_NAMES

from . import commands as cmd
from .modes import RunMode, Status
from .motions import Stream

if TYPE_CHECKING:
    from .controller import Controller

N: Final = len(JOINT_NAMES)  # the document's joints, in its order
EE_IK_STEPS: Final = 5  # damped least-squares steps per end-effector frame


def apply(ctl: Controller, c: cmd.Command, t: float) -> None:
    """Apply one command at the start of a cycle (the loop's thread)."""
    match c:
        case cmd.TrackJoints(idx, target):
            if (
                ctl.goals.active is None
                and ctl.status != Status.ERROR
                and ctl.mode != RunMode.SLEEP
            ):
                ctl.tracker.track_to(idx, target)
        case cmd.StreamFrame(s, data, finished):
            _frame(ctl, s, data, finished, t)
        case cmd.CloseStream(s, why):
            active = ctl.goals.active
            if isinstance(active, Stream) and active is s and not s.closed:
                ctl._close_stream(s, why)
        case cmd.StopMove(stop):
            ctl._stop_all(stop, "dropped by StopMove")
        case cmd.Hold(why):
            ctl._stop_all(None, why)
            ctl._reset_tracker(stop=True)  # a joint_position target too: rest from here
        case cmd.Cancel(motion):
            active = ctl.goals.active
            if active is not None and motion is active:
                ctl.goals.latest_errordrop = active.request_id
                ctl._stop_active("canceled")
        case cmd.UpdateLimits():
            ctl._set_limits()
        case cmd.SetTcp(side, pose):
            ctl.kin.set_tcp(side, pose)
        case cmd.ClearError():
            if ctl.status == Status.ERROR:
                ctl.status = Status.IDLE
                ctl.error = ""
                ctl.error_code = [0] * N
                ctl.safety.reset()
        case cmd.SwitchMode(mode):
            ctl._switch_mode(mode)
        case cmd.SetJointGains(stiffness, damping):
            if stiffness is not None:
                ctl.laws.gains.stiffness = stiffness
            if damping is not None:
                ctl.laws.gains.damping = damping
        case cmd.MotorDropout(joint, seconds):
            ctl._dropout(joint, seconds, t)
        case cmd.SetCartesianGains(stiffness, ratio):
            if stiffness is not None:
                ctl.laws.gains.cart_stiffness = stiffness
            if ratio is not None:
                ctl.laws.gains.cart_damping_ratio = ratio


def _frame(ctl: Controller, s: Stream, data: Any, finished: bool, t: float) -> None:
    """A stream frame reaches the tracker (the IK first, for an end-effector stream)."""
    if not isinstance(ctl.goals.active, Stream) or s is not ctl.goals.active or s.closed:
        return
    s.last_frame = t
    s.frames += 1
    if ctl.frame_applied is not None:  # a benchmark's probe
        ctl.frame_applied.append(time.perf_counter())
    if data is not None:
        if s.ee:
            q = (ctl.ref.q if s.prev_q is None else s.prev_q).copy()
            for side, T in data.items():
                for _ in range(EE_IK_STEPS):
                    ctl.kin.ik_step(q, side, T)
            s.prev_q = q
            ctl.tracker.stream_target(s, t, q[s.idx], finished)
        else:
            ctl.tracker.stream_target(s, t, data, finished)
    if finished:
        ctl._close_stream(s, "streaming_finished")
