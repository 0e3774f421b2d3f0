"""Section 2, whole-body coordination: the server state's fields, refusals of bad goals
and properties, and (with ``--allow-motion``) small moves of each arm and the torso,
StopMove, a joint stream, the shared request-id counter and set_property round trips,
each put back where it started."""

from __future__ import annotations

import itertools
import json
import math
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, Final

import numpy as np

from schemas import (
    JOINT_NAMES,
    MOTION_GROUPS,
    STATUS_NAMES,
    STATUS_SUCCEEDED,
    MoveRobot_Feedback,
)
from schemas.protocol import (
    CANCEL_NONE,
    STATUS_CANCELED,
    STATUS_EXECUTING,
    GoalStatusArray,
)
from schemas.wholebody import MOTOR_ERRORS, RUN_MODE_NAMES, SERVER_STATUS

from ..client import Goal
from .context import Context, poll
from .fields import finite_within, length, messages, unit_quaternion
from .joints import step_inward
from .registry import CheckFailed, check

W = "2. Whole-body coordination"
STATE = "/feedback/robot_server_state"
MOVE = "/control/move_robot"
PROP = "/control/set_property"
STREAM = "/control/streaming_command"
#: rad each joint of a group moves, and how near the target / the start it must end
STEP: Final = 0.05
REACHED: Final = 0.01
#: m a MoveLine goes up and back, and how near it must end
LINE: Final = 0.02
LINE_REACHED: Final = 0.003
#: frames of the joint stream, and the robot time between two frames that is this
#: machine's stall rather than the robot's (a stream's watchdog is 0.2 s in the sim)
STREAM_FRAMES: Final = 25
STALL_S: Final = 0.1
#: streams tried at most while each one ends by this client's own stalls (a loaded
#: machine, a simulator faster than real time): the check is of the robot, not the client
STREAM_TRIES: Final = 4
#: the start-up values set_property's round trips return to (the document has no getter)
SPEED_RATIO_START: Final = "1.0"
#: the speed ratio of the StopMove and cancel checks' moves
SLOW_RATIO: Final = "0.2"
TCP_START: Final = "0, 0, 0, 1, 0, 0, 0"


@check("wholebody.state_fields", f"{W} (RobotServerState)")
def state_fields(ctx: Context) -> str:
    """Every server state has a documented status and run mode, 20 motors and joints,
    12 wrench and 14 pose values, motor error codes of the document, ids in order."""
    ctx.need(STATE)
    ms = messages(ctx.sample(STATE))
    for m in ms:
        if m.status not in SERVER_STATUS:
            raise CheckFailed(f"{STATE}: status {m.status!r} is not one of {SERVER_STATUS}")
        if m.run_mode not in RUN_MODE_NAMES:
            raise CheckFailed(f"{STATE}: run_mode {m.run_mode!r} not one of {RUN_MODE_NAMES}")
        for f, n in (
            ("motor_status", 20),
            ("motor_temperature", 20),
            ("motor_error_code", 20),
            ("joint_position", 20),
            ("joint_velocity", 20),
            ("joint_torque", 20),
            ("force_sensor", 12),
            ("ee_pose", 14),
            ("torso_pose_X_Z_RY", 3),
        ):
            length(STATE, f, getattr(m, f), n)
        bad = [c for c in m.motor_error_code if c not in MOTOR_ERRORS]
        if bad:
            raise CheckFailed(f"{STATE}: motor_error_code {bad} not of {sorted(MOTOR_ERRORS)}")
        finite_within(STATE, "motor_temperature", m.motor_temperature, -40, 150, "deg C")
        finite_within(STATE, "joint_position", m.joint_position, -math.pi, math.pi, "rad")
        finite_within(STATE, "force_sensor", m.force_sensor, -1e4, 1e4)
        if m.latest_finished_id > m.latest_queued_id:
            raise CheckFailed(
                f"{STATE}: latest_finished_id {m.latest_finished_id} > latest_queued_id "
                f"{m.latest_queued_id} (ruling 23)"
            )
    last = ms[-1]
    return f"{len(ms)} states; status {last.status}, run mode {last.run_mode}"


@check("wholebody.ee_quaternions", f"{W}; ruling 4 ([x, y, z, qw, qx, qy, qz], unit norm)")
def ee_quaternions(ctx: Context) -> str:
    """Both end-effector poses carry a unit quaternion (w first) in every state."""
    ctx.need(STATE)
    ms = messages(ctx.sample(STATE))
    for m in ms:
        unit_quaternion(STATE, "ee_pose[3:7]", m.ee_pose[3:7])
        unit_quaternion(STATE, "ee_pose[10:14]", m.ee_pose[10:14])
    return f"{2 * len(ms)} poses of unit norm"


def _goal_refused(ctx: Context, goal: dict[str, Any], code: str, field: str) -> str:
    with ctx.still(f"goal {goal}"):
        a = ctx.goal_raw(MOVE, json.dumps(goal).encode())
    r = a.ok if isinstance(a.ok, dict) else {}
    if r.get("accepted") is not False:
        raise CheckFailed(f"goal {goal} got {a.ok or a.err}")
    if r.get("code") != code or r.get("field") != field:
        raise CheckFailed(
            f"goal {goal}: [{r.get('code')}] field {r.get('field')!r}; {code} {field} expected"
        )
    return f"[{code}] {r.get('message')}"


@check("wholebody.refuse_out_of_range", f"{W} (MoveJoint targets in [-pi, pi])")
def refuse_out_of_range(ctx: Context) -> str:
    """A MoveJoint target outside [-pi, pi] rad is refused naming the value."""
    goal = {"type": "MoveJoint", "motion_group": "Primary", "target": [4.0] + [0.0] * 6}
    return _goal_refused(ctx, goal, "out_of_range", "target[0]")


@check("wholebody.refuse_quaternion", f"{W}; ruling 4 (unit quaternions)")
def refuse_quaternion(ctx: Context) -> str:
    """A MoveLine target whose quaternion is not of unit norm is refused naming it."""
    goal = {"type": "MoveLine", "motion_group": "Primary", "target": [0.4, 0.3, 1.2, 2, 0, 0, 0]}
    return _goal_refused(ctx, goal, "not_unit_quaternion", "target[3:7]")


@check("wholebody.refuse_wrong_type", W)
def refuse_wrong_type(ctx: Context) -> str:
    """A goal whose target is not a list of numbers is refused naming the field."""
    goal = {"type": "MoveJoint", "motion_group": "Torso", "target": "up"}
    return _goal_refused(ctx, goal, "wrong_type", "target")


@check("wholebody.refuse_bad_enum", W)
def refuse_bad_enum(ctx: Context) -> str:
    """A goal with a motion type the document does not have is refused naming type."""
    goal = {"type": "MoveJump", "motion_group": "Torso", "target": []}
    return _goal_refused(ctx, goal, "bad_enum", "type")


def _property_refused(ctx: Context, req: dict[str, str], code: str, field: str) -> str:
    """A refused set_property: a reply_err naming the field, or (ruling 25) a reply with
    request_id 0 and success false saying why; either way no id is taken."""
    with ctx.still(f"set_property {req}"):
        a = ctx.call_raw(PROP, json.dumps(req).encode())
    if a.err is not None:
        if a.code() != code or a.field() != field:
            raise CheckFailed(f"{req}: [{a.code()}] field {a.field()!r}; {code} {field} expected")
        return f"[{code}] {a.err.get('message')}"
    r = a.ok if isinstance(a.ok, dict) else {}
    if r.get("request_id") != 0 or r.get("success") is not False:
        raise CheckFailed(f"{req} was not refused: {r} (ruling 25: request_id 0)")
    if field not in str(r.get("message", "")):
        raise CheckFailed(f"{req}: refused, but the message does not name {field!r}: {r}")
    return f"request_id 0: {r.get('message')}"


@check("wholebody.refuse_property_range", f"{W} (SpeedRatio [0.01, 1.0]); ruling 25")
def refuse_property_range(ctx: Context) -> str:
    """SpeedRatio 2.0 is refused naming value, and takes no request id."""
    return _property_refused(
        ctx, {"property_type": "SpeedRatio", "value": "2.0"}, "out_of_range", "value"
    )


@check("wholebody.refuse_property_type", f"{W} (the twelve property types); ruling 25")
def refuse_property_type(ctx: Context) -> str:
    """A property_type the document does not have is refused naming property_type."""
    return _property_refused(
        ctx, {"property_type": "Speed", "value": "0.5"}, "bad_enum", "property_type"
    )


@check("wholebody.refuse_stream_id", f"{W}; ruling 7 (streams quote their request_id)")
def refuse_stream_id(ctx: Context) -> str:
    """A streaming frame with request_id 0 (no stream) is refused naming request_id."""
    with ctx.still("a streaming frame without a stream"):
        ev = ctx.put_raw(STREAM, b'{"request_id": 0, "position": [0, 0, 0]}')
    if ev.code != "out_of_range" or ev.field != "request_id":
        raise CheckFailed(f"event [{ev.code}] field {ev.field!r}; out_of_range request_id")
    return f"[{ev.code}] {ev.message}"


# --- motion -----------------------------------------------------------------------------


def _state(ctx: Context) -> Any:
    return ctx.robot.next(STATE, timeout=ctx.options.timeout)


def _q(ctx: Context, group: str) -> np.ndarray:
    st = _state(ctx)
    idx = [JOINT_NAMES.index(n) for n in MOTION_GROUPS[group]]
    return np.array([st.joint_position[i] for i in idx])


def _move(
    ctx: Context, type_: str, group: str, target: list[float], feedback: list[Any] | None = None
) -> Goal:
    goal = {"type": type_, "motion_group": group, "target": target}
    cb = feedback.append if feedback is not None else None
    return ctx.robot.send_goal(MOVE, goal, on_feedback=cb, timeout=ctx.options.timeout)


def _succeeded(ctx: Context, g: Goal, what: str) -> Any:
    r = g.result(timeout=4 * ctx.options.timeout)
    if r.status != STATUS_SUCCEEDED or not r.result.success:
        raise CheckFailed(
            f"{what}: {STATUS_NAMES.get(r.status, r.status)}, success {r.result.success}: "
            f"{r.result.message}"
        )
    return r.result


def _group_there_and_back(ctx: Context, group: str) -> str:
    ctx.need_motion(MOVE, STATE)
    start = _q(ctx, group)
    joints = MOTION_GROUPS[group]
    target = np.array([step_inward(ctx, q, n, STEP) for q, n in zip(start, joints, strict=True)])
    ids = []
    for goal, what in ((target, "out"), (start, "back")):
        fb: list[MoveRobot_Feedback] = []
        res = _succeeded(ctx, _move(ctx, "MoveJoint", group, goal.tolist(), fb), f"{group} {what}")
        ids.append(res.request_id)
        err = float(np.max(np.abs(_q(ctx, group) - goal)))
        if err > REACHED:
            raise CheckFailed(f"{group} {what}: ended {err:.4f} rad from its target")
        bad = [f for f in fb if not 0.0 <= f.progress <= 1.0 or f.request_id not in (0, ids[-1])]
        if bad:
            raise CheckFailed(f"{group} {what}: feedback {bad[0]} (progress 0-1, its request_id)")
    if not ids[0] < ids[1]:
        raise CheckFailed(f"request ids {ids} do not increase (ruling 6)")
    st = _state(ctx)
    if st.latest_finished_id < ids[1]:
        raise CheckFailed(f"latest_finished_id {st.latest_finished_id} after request {ids[1]}")
    return f"{len(joints)} joints by {STEP} rad and back; request ids {ids[0]}, {ids[1]}"


@check("wholebody.move_primary", f"{W} (MoveJoint, Primary = the left arm)", motion=True)
def move_primary(ctx: Context) -> str:
    """The left arm (Primary) moves each joint 0.05 rad with MoveJoint and back."""
    return _group_there_and_back(ctx, "Primary")


@check("wholebody.move_secondary", f"{W} (MoveJoint, Secondary = the right arm)", motion=True)
def move_secondary(ctx: Context) -> str:
    """The right arm (Secondary) moves each joint 0.05 rad with MoveJoint and back."""
    return _group_there_and_back(ctx, "Secondary")


@check("wholebody.move_torso", f"{W} (MoveJoint, Torso); ruling 3", motion=True)
def move_torso(ctx: Context) -> str:
    """The torso (ANKLE, KNEE, BUTTOCK) moves each joint 0.05 rad with MoveJoint and back."""
    return _group_there_and_back(ctx, "Torso")


def _pose(ctx: Context, group: str) -> np.ndarray:
    ee = np.array(_state(ctx).ee_pose)
    return ee[:7] if group == "Primary" else ee[7:14]


def _line_up_and_back(ctx: Context, group: str) -> str:
    ctx.need_motion(MOVE, STATE)
    start = _pose(ctx, group)
    up = start.copy()
    up[2] += LINE
    for goal, what in ((up, "up"), (start, "back")):
        _succeeded(ctx, _move(ctx, "MoveLine", group, goal.tolist()), f"MoveLine {group} {what}")
        err = float(np.linalg.norm(_pose(ctx, group)[:3] - goal[:3]))
        if err > LINE_REACHED:
            raise CheckFailed(f"MoveLine {group} {what}: ended {err * 1e3:.1f} mm from its target")
    return f"the tool {LINE * 100:g} cm up in a straight line and back"


@check("wholebody.line_primary", f"{W} (MoveLine, [x, y, z, qw, qx, qy, qz])", motion=True)
def line_primary(ctx: Context) -> str:
    """The left tool moves 2 cm up with MoveLine and back, ending within 3 mm."""
    return _line_up_and_back(ctx, "Primary")


@check("wholebody.line_secondary", f"{W} (MoveLine, [x, y, z, qw, qx, qy, qz])", motion=True)
def line_secondary(ctx: Context) -> str:
    """The right tool moves 2 cm up with MoveLine and back, ending within 3 mm."""
    return _line_up_and_back(ctx, "Secondary")


@check("wholebody.stop_move", f"{W}; ruling 6 (StopMove stops and drops the queue)", motion=True)
def stop_move(ctx: Context) -> str:
    """StopMove, sent while the left arm runs the first of four queued moves, succeeds,
    drops what is queued and leaves the arm at rest; then the arm goes back."""
    ctx.need_motion(MOVE, STATE)
    group = "Primary"
    start = _q(ctx, group)
    out = np.array(
        [step_inward(ctx, q, n, 2 * STEP) for q, n in zip(start, MOTION_GROUPS[group], strict=True)]
    )
    with _slowly(ctx):
        queued = [_move(ctx, "MoveJoint", group, t.tolist()) for t in (out, start, out, start)]
        # StopMove once the first move runs (its feedback says so)
        poll(
            lambda: bool(queued[0].feedback) or queued[0].done(),
            time.monotonic() + ctx.options.timeout,
        )
        stop = _move(ctx, "StopMove", "WholeBody", [])
        _succeeded(ctx, stop, "StopMove")
        outcomes = [g.result(timeout=4 * ctx.options.timeout) for g in queued]
    names = [STATUS_NAMES.get(r.status, str(r.status)) for r in outcomes]
    if outcomes[-1].status == STATUS_SUCCEEDED:
        raise CheckFailed(f"the queued moves ended {names}: StopMove dropped none")
    dropped = [r for r in outcomes if r.status != STATUS_SUCCEEDED]
    if any(r.result.success for r in dropped):
        raise CheckFailed(f"a stopped move says success = true (ruling 22): {names}")
    rest = poll(
        lambda: float(np.max(np.abs(_state(ctx).joint_velocity), initial=0.0)) < 0.01,
        time.monotonic() + ctx.options.timeout,
    )
    if not rest:
        raise CheckFailed("the joints were still moving after StopMove")
    _succeeded(ctx, _move(ctx, "MoveJoint", group, start.tolist()), "back to the start")
    return f"queued moves ended {names}; at rest, then back"


@check("wholebody.cancel", f"{W}; ruling 22 and WIRE.md Actions (status codes)", motion=True)
def cancel(ctx: Context) -> str:
    """A queued move canceled before it runs ends CANCELED (5) with success false, the
    one before it SUCCEEDED (4); the status key showed the first EXECUTING (2) and
    each goal's end. Then the arm goes back."""
    ctx.need_motion(MOVE, STATE)
    group = "Secondary"
    start = _q(ctx, group)
    out = np.array(
        [step_inward(ctx, q, n, STEP) for q, n in zip(start, MOTION_GROUPS[group], strict=True)]
    )
    seen: dict[str, set[int]] = {}
    lock = threading.Lock()

    def on_status(msg: GoalStatusArray) -> None:
        with lock:
            for s in msg.status_list:
                seen.setdefault(s.goal_id, set()).add(s.status)

    sub = ctx.robot.node.subscribe(f"{ctx.served(MOVE)}/_action/status", GoalStatusArray, on_status)
    try:
        with _slowly(ctx):
            first = _move(ctx, "MoveJoint", group, out.tolist())
            second = _move(ctx, "MoveJoint", group, start.tolist())
            rc = second.cancel(ctx.options.timeout).return_code
            a = first.result(timeout=4 * ctx.options.timeout)
            b = second.result(timeout=ctx.options.timeout)
            poll(
                lambda: (
                    {STATUS_SUCCEEDED} <= seen.get(first.goal_id, set())
                    and {STATUS_CANCELED} <= seen.get(second.goal_id, set())
                ),
                time.monotonic() + ctx.options.timeout,
            )
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]  # zenoh stub
    back = _move(ctx, "MoveJoint", group, start.tolist())
    _succeeded(ctx, back, "back to the start")
    if rc != CANCEL_NONE:
        raise CheckFailed(f"cancel_goal of a queued move answered return_code {rc}, 0 expected")
    if b.status != STATUS_CANCELED or b.result.success:
        raise CheckFailed(
            f"the canceled move ended {STATUS_NAMES.get(b.status)}, success {b.result.success}"
        )
    if a.status != STATUS_SUCCEEDED or not a.result.success:
        raise CheckFailed(f"the move before it ended {STATUS_NAMES.get(a.status)}")
    with lock:
        sa, sb = seen.get(first.goal_id, set()), seen.get(second.goal_id, set())
    if not {STATUS_EXECUTING, STATUS_SUCCEEDED} <= sa or STATUS_CANCELED not in sb:
        raise CheckFailed(
            f"_action/status showed {sorted(sa)} for the first move (2 and 4 expected) and "
            f"{sorted(sb)} for the canceled one (5 expected)"
        )
    return "CANCELED (5), success false; the move before it SUCCEEDED (4); status 2 then 4"


@check("wholebody.stop_without_group", f"{W}; ruling 24 (StopMove needs no group)", motion=True)
def stop_without_group(ctx: Context) -> str:
    """A StopMove goal with no motion_group is accepted and succeeds (a whole-robot stop)."""
    ctx.need_motion(MOVE)
    a = ctx.goal_raw(MOVE, b'{"type": "StopMove"}')
    r = a.ok if isinstance(a.ok, dict) else {}
    if r.get("accepted") is not True:
        raise CheckFailed(
            f"refused: [{r.get('code')}] {r.get('message')} (ruling 24 accepts it)"
            if r
            else f"got {a.err}"
        )
    body = b'{"goal_id": "' + str(r["goal_id"]).encode() + b'"}'
    res = ctx.ask(f"{ctx.key(MOVE)}/_action/get_result", body)
    got = res.ok if isinstance(res.ok, dict) else {}
    if got.get("status") != STATUS_SUCCEEDED:
        raise CheckFailed(f"ended {got or res.err}; SUCCEEDED expected")
    return "accepted and SUCCEEDED"


@check("wholebody.stream", f"{W}; ruling 7 (joint streaming)", motion=True)
def stream(ctx: Context) -> str:
    """A joint stream on the left arm (StartJointStreaming, frames quoting its request
    id, one a server state) moves LEFT_J1 0.03 rad; the arm then goes back."""
    ctx.need_motion(MOVE, STREAM, STATE)
    group = "Primary"
    start = _q(ctx, group)
    target = start.copy()
    target[0] = step_inward(ctx, start[0], MOTION_GROUPS[group][0], 0.03)
    rid, ev, gap = _stream_once(ctx, start, target)
    gaps: list[float] = []
    while ev is not None and gap > STALL_S and len(gaps) < STREAM_TRIES - 1:
        # this machine stalled between two frames for longer than the watchdog: not the
        # robot's doing (the watchdog did its job); again from the start
        gaps.append(gap)
        _succeeded(ctx, _move(ctx, "MoveJoint", group, start.tolist()), "back to the start")
        rid, ev, gap = _stream_once(ctx, start, target)
    retried = (
        f"; retried {len(gaps)} time(s) after this client stalled (frames "
        f"{', '.join(f'{g:.3f}' for g in gaps)} s of robot time apart)"
        if gaps
        else ""
    )
    if ev is not None:
        _succeeded(ctx, _move(ctx, "MoveJoint", group, start.tolist()), "back to the start")
        raise CheckFailed(
            f"a frame was refused: [{ev.code}] {ev.message} (frames at most {gap:.3f} s of "
            f"robot time apart; the stream's watchdog ends a stream without frames){retried}"
        )
    reached = poll(
        lambda: float(np.max(np.abs(_q(ctx, group) - target))) <= REACHED,
        time.monotonic() + ctx.options.timeout,
    )
    err = float(np.max(np.abs(_q(ctx, group) - target)))
    _succeeded(ctx, _move(ctx, "MoveJoint", group, start.tolist()), "back to the start")
    if not reached:
        raise CheckFailed(f"the stream ended {err:.4f} rad from its last frame{retried}")
    return (
        f"request_id {rid}, {STREAM_FRAMES} frames, reached within {REACHED} rad, "
        f"then back{retried}"
    )


def _stream_once(ctx: Context, start: np.ndarray, target: np.ndarray) -> tuple[int, Any, float]:
    """One stream from ``start`` to ``target``: its request id, the first refusal of a
    frame (None), and the longest robot time between two frames sent (s)."""
    mark = ctx.event_mark()
    sent: list[int] = []
    with ctx.robot.subscribe(STATE, keep=1) as states, ctx.robot.left_arm.stream() as s:
        rid = s.request_id
        for k in range(1, STREAM_FRAMES + 1):
            # one frame per state: paced by the robot's clock, well inside its watchdog
            sent.append(states.wait(ctx.options.timeout).timestamp)
            s.send(start + (target - start) * k / STREAM_FRAMES)
        states.wait(ctx.options.timeout)
    ev = ctx.next_event(ctx.served(STREAM), mark, timeout=0.01)
    gap = max((b - a for a, b in itertools.pairwise(sent)), default=0) * 1e-9
    return rid, ev, gap


def _set(ctx: Context, ptype: str, value: str) -> int:
    r = ctx.robot.call(PROP, {"property_type": ptype, "value": value}, ctx.options.timeout)
    if not r.success or r.request_id < 1:
        raise CheckFailed(f"{ptype} {value!r}: request_id {r.request_id}, {r.message!r}")
    return int(r.request_id)


@contextmanager
def _slowly(ctx: Context) -> Iterator[None]:
    """SpeedRatio 0.2 for the block, then the start-up 1.0: motions long enough that a
    stop or a cancel sent while they run arrives while they run, on a loaded machine."""
    _set(ctx, "SpeedRatio", SLOW_RATIO)
    try:
        yield
    finally:
        _set(ctx, "SpeedRatio", SPEED_RATIO_START)


@check("wholebody.ids", f"{W}; rulings 6 and 23 (one request-id counter)", motion=True)
def ids(ctx: Context) -> str:
    """set_property and move_robot take ids from one counter, in order; set_property
    does not move latest_queued_id."""
    ctx.need_motion(MOVE, PROP, STATE)
    q = _q(ctx, "Torso")
    a = _succeeded(ctx, _move(ctx, "MoveJoint", "Torso", q.tolist()), "MoveJoint").request_id
    queued = _state(ctx).latest_queued_id
    b = _set(ctx, "SpeedRatio", SPEED_RATIO_START)
    after = _state(ctx).latest_queued_id
    c = _succeeded(ctx, _move(ctx, "MoveJoint", "Torso", q.tolist()), "MoveJoint").request_id
    if not a < b < c:
        raise CheckFailed(f"move {a}, set_property {b}, move {c}: not one counter (ruling 6)")
    if after != queued:
        raise CheckFailed(f"set_property moved latest_queued_id {queued} -> {after} (ruling 23)")
    return f"move {a} < set_property {b} < move {c}"


@check("wholebody.speed_ratio", f"{W} (SetProperty SpeedRatio)", motion=True)
def speed_ratio(ctx: Context) -> str:
    """SpeedRatio 0.5 is accepted with an id, and set back to 1.0 (the start-up value)."""
    ctx.need_motion(PROP)
    a = _set(ctx, "SpeedRatio", "0.5")
    b = _set(ctx, "SpeedRatio", SPEED_RATIO_START)
    return f"0.5 (request {a}) then {SPEED_RATIO_START} (request {b})"


def _tcp_round_trip(ctx: Context, ptype: str, group: str) -> float:
    start = _pose(ctx, group)
    _set(ctx, ptype, "0, 0, 0.1, 1, 0, 0, 0")
    shifted = poll(
        lambda: abs(np.linalg.norm(_pose(ctx, group)[:3] - start[:3]) - 0.1) < 0.002,
        time.monotonic() + ctx.options.timeout,
    )
    moved = float(np.linalg.norm(_pose(ctx, group)[:3] - start[:3]))
    _set(ctx, ptype, TCP_START)
    back = poll(
        lambda: np.linalg.norm(_pose(ctx, group)[:3] - start[:3]) < 0.001,
        time.monotonic() + ctx.options.timeout,
    )
    if not shifted:
        raise CheckFailed(f"{ptype} 10 cm along the flange moved ee_pose {moved * 100:.1f} cm")
    if not back:
        raise CheckFailed(
            f"{ptype} set back to {TCP_START!r}, ee_pose is not where it started: the tool "
            "frame was not the start-up one before the check (it is now)"
        )
    return moved


@check("wholebody.tool_frames", f"{W} (SetProperty TcpPrimary / TcpSecondary)", motion=True)
def tool_frames(ctx: Context) -> str:
    """A tool frame 10 cm along each flange moves ee_pose by 10 cm; set back to the
    start-up frame, ee_pose is where it was."""
    ctx.need_motion(PROP, STATE)
    a = _tcp_round_trip(ctx, "TcpPrimary", "Primary")
    b = _tcp_round_trip(ctx, "TcpSecondary", "Secondary")
    return f"ee_pose moved {a * 100:.1f} cm and {b * 100:.1f} cm, then back"
