"""Requests from other threads, checked before they reach the loop.

A joint_position command, a stream frame and a MoveRobot goal are checked here against
the controller's state and limits (raising CommandError with the field and the rule,
and then nothing moves) and become a command for the loop (:mod:`.commands`) or a
planned motion in the queue (:mod:`.goals`). Planning runs on the requesting thread,
with kinematics of its own, never on the loop's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Final

import numpy as np

from schemas import JOINT_INDEX, JOINT_NAMES, CommandError

from . import commands as cmd
from .goals import Ticket
from .kinematics import pose_to_se3
from .limits import Limits
from .modes import RunMode, Status
from .motions import JointMove, LineMove, Motion, MotionError, Stream, TorsoLine

if TYPE_CHECKING:
    from .controller import Controller

EE_SIDES: Final = {"Primary": ("left",), "Secondary": ("right",), "BothArms": ("left", "right")}


def check_ready(ctl: Controller, what: str) -> None:
    """A motion is refused in Error, asleep and in drag mode."""
    if ctl.status == Status.ERROR:
        raise CommandError(
            "robot_error",
            f"{what} refused: the robot is in Error ({ctl.error}); set_property ClearError first",
            "",
        )
    if ctl.motors.dropped:
        names = ", ".join(JOINT_NAMES[j] for j in ctl.motors.offline())
        raise CommandError(
            "robot_init",
            f"{what} refused: the robot is in Init, motor {names} is not in EtherCAT OP "
            "(code 30); it moves again once every motor is back",
            "",
        )
    if ctl.mode == RunMode.SLEEP:
        raise CommandError(
            "robot_asleep", f'{what} refused: the robot sleeps (EnableSleep "0" wakes it)', ""
        )
    if ctl.mode == RunMode.DRAG:
        raise CommandError(
            "robot_in_drag",
            f'{what} refused: the robot is in drag mode (EnableDrag "0" first)',
            "",
        )


def check_targets(lim: Limits, idx: np.ndarray, values: np.ndarray) -> None:
    """Joint targets within each joint's own range (narrower than [-pi, pi])."""
    for k, j in enumerate(idx):
        if not lim.lower[j] <= values[k] <= lim.upper[j]:
            raise CommandError(
                "out_of_range",
                f"{values[k]:.4f} rad is beyond {JOINT_NAMES[j]}'s limits "
                f"[{lim.lower[j]:.3f}, {lim.upper[j]:.3f}] rad",
                f"position[{k}]",
            )


def joint_command(ctl: Controller, names: list[str], positions: list[float]) -> cmd.TrackJoints:
    """/control/joint_position: targets for the named joints, refused while a motion runs."""
    check_ready(ctl, "joint_position")
    idx = np.array([JOINT_INDEX[n] for n in names])
    target = np.asarray(positions, dtype=float)
    check_targets(ctl.limits, idx, target)
    rid = ctl.goals.busy_with()
    if rid is not None:
        raise CommandError(
            "busy", f"joint_position refused: motion {rid} is running (StopMove first)", ""
        )
    return cmd.TrackJoints(idx, target)


def stream_command(
    ctl: Controller, request_id: int, position: list[float], finished: bool
) -> cmd.StreamFrame:
    """/control/streaming_command: one frame of the open stream, checked."""
    with ctl.goals.lock:
        s = ctl.goals.active
    if not isinstance(s, Stream) or s.closed:
        raise CommandError(
            "no_stream", f"no stream is open (got request_id {request_id})", "request_id"
        )
    if request_id != s.request_id:
        raise CommandError(
            "bad_value", f"the open stream is {s.request_id}, got {request_id}", "request_id"
        )
    if finished and not position:
        return cmd.StreamFrame(s, None, True)
    n = s.expected_length()
    if len(position) != n:
        raise CommandError(
            "bad_length",
            f"the {s.kind} stream on {s.group} takes {n} values, got {len(position)}",
            "position",
        )
    x = np.asarray(position, dtype=float)
    if s.ee:
        targets = {}
        for k, side in enumerate(EE_SIDES[s.group]):
            qv = x[7 * k + 3 : 7 * k + 7]
            norm = float(np.linalg.norm(qv))
            if abs(norm - 1.0) > 1e-3:
                raise CommandError(
                    "not_unit_quaternion",
                    f"quaternion must have unit norm (within 0.001), got norm {norm:.6g}",
                    f"position[{7 * k + 3}:{7 * k + 7}]",
                )
            targets[side] = pose_to_se3(x[7 * k : 7 * k + 7])
        return cmd.StreamFrame(s, targets, finished)
    check_targets(ctl.limits, s.idx, x)
    return cmd.StreamFrame(s, x, finished)


def plan_and_queue(ctl: Controller, goal: Any, ticket: Ticket) -> Motion:
    """Plan a MoveRobot goal from where the queue will leave the robot and queue it; a
    refused goal comes back finished (nothing moves)."""
    rid, t, g = ticket.request_id, goal.type, goal.motion_group
    goals = ctl.goals

    def refuse(m: Motion, why: str) -> Motion:
        m.finish(False, why)
        with goals.lock:
            goals.latest_errordrop = rid
        return m

    if ticket.epoch != goals.epoch:
        return refuse(Motion(rid, g), goals.epoch_reason)
    try:
        check_ready(ctl, t)
    except CommandError as e:
        return refuse(Motion(rid, g), str(e))
    motion: Motion
    if t == "MoveJoint":
        motion = JointMove(rid, g, goal.target)
    elif t == "MoveLine":
        motion = (
            TorsoLine(rid, goal.target, ctl.speed_ratio)
            if g == "Torso"
            else LineMove(rid, g, goal.target, ctl.speed_ratio)
        )
    else:
        motion = Stream(rid, g, t == "StartEEPoseStreaming", ctl.stream_watchdog)
    with goals.lock:
        prev = goals.queue[-1] if goals.queue else goals.active
        start = prev.final_q if prev is not None and prev.final_q is not None else ctl.ref.q.copy()
    try:
        motion.plan(start, ctl.limits, ctl.planning_kin())
    except MotionError as e:
        return refuse(motion, str(e))
    with goals.lock:
        if ticket.epoch != goals.epoch:  # a stop or a fault came while we planned
            motion.finish(False, goals.epoch_reason)
            goals.latest_errordrop = rid
            return motion
        goals.queue.append(motion)
        goals.latest_queued = rid
        # a new motion ends an open stream (ruling 7)
        active = goals.active
        if isinstance(active, Stream) and not active.closed:
            ctl.post(cmd.CloseStream(active, "a new motion was queued"))
    return motion
