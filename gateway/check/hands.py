"""Section 3, dexterous hands and grippers: their feedback's names, ranges and states,
refusals of bad commands, and (with ``--allow-motion``) each fitted tool closed a little
and opened back to where it was. A tool that is not fitted publishes state 3 UNKNOWN
(or is listed unavailable) and its moves are skipped; an arm with neither fails."""

from __future__ import annotations

import functools
import time
from typing import Any, Final

import numpy as np

from schemas import HAND_JOINTS
from schemas.hands import GRIPPER_JOINTS, UNKNOWN

from .context import Context, poll
from .fields import finite_within, length, messages
from .registry import CheckFailed, Skip, check

H = "3. Dexterous hands and grippers"
SIDES: Final = ("left", "right")
#: percent a tool closes and opens back, and how near it must end
STEP: Final = 10.0
REACHED: Final = 3.0


def fitted(ctx: Context, kind: str, side: str) -> bool:
    """Whether the gateway serves this tool and its feedback says it is connected."""
    name = f"/feedback/{kind}/{side}"
    if not ctx.available(name):
        return False
    ms = ctx.sample(name).messages
    return bool(ms) and any(s != UNKNOWN for s in ms[-1].state)


def _hand_feedback(ctx: Context, side: str) -> str:
    name = f"/feedback/hand/{side}"
    ctx.need(name)
    ms = messages(ctx.sample(name))
    for m in ms:
        if tuple(m.name) != HAND_JOINTS:
            raise CheckFailed(f"{name}: name {m.name}, the document {list(HAND_JOINTS)} (ruling 1)")
        for f in ("position", "velocity", "current", "state"):
            length(name, f, getattr(m, f), 6)
        finite_within(name, "position", m.position, 0, 100, "%")
        finite_within(name, "current", m.current, -100, 100, "%")
        finite_within(name, "velocity", m.velocity, -1e4, 1e4, "%/s")
        finite_within(name, "state", m.state, 0, 3)
    unknown = all(s == UNKNOWN for s in ms[-1].state)
    return f"{len(ms)} messages in range" + ("; not fitted (state 3 UNKNOWN)" if unknown else "")


def _gripper_feedback(ctx: Context, side: str) -> str:
    name = f"/feedback/gripper/{side}"
    ctx.need(name)
    ms = messages(ctx.sample(name))
    for m in ms:
        if tuple(m.name) != GRIPPER_JOINTS:
            raise CheckFailed(f"{name}: name {m.name}, the document {list(GRIPPER_JOINTS)}")
        length(name, "position", m.position, 1)
        length(name, "state", m.state, 1)
        finite_within(name, "position", m.position, 0, 100, "%")
        finite_within(name, "state", m.state, 0, 3)
    unknown = all(s == UNKNOWN for s in ms[-1].state)
    return f"{len(ms)} messages in range" + ("; not fitted (state 3 UNKNOWN)" if unknown else "")


@check("hands.left_hand_feedback", f"{H} (hand state); ruling 1")
def left_hand_feedback(ctx: Context) -> str:
    """The left hand's feedback names the six joints in order, position 0-100 %, states 0-3."""
    return _hand_feedback(ctx, "left")


@check("hands.right_hand_feedback", f"{H} (hand state); ruling 1")
def right_hand_feedback(ctx: Context) -> str:
    """The right hand's feedback names the six joints in order, position 0-100 %, states 0-3."""
    return _hand_feedback(ctx, "right")


@check("hands.left_gripper_feedback", f"{H} (gripper state)")
def left_gripper_feedback(ctx: Context) -> str:
    """The left gripper's feedback names FINGER, closure 0-100 %, state 0-3."""
    return _gripper_feedback(ctx, "left")


@check("hands.right_gripper_feedback", f"{H} (gripper state)")
def right_gripper_feedback(ctx: Context) -> str:
    """The right gripper's feedback names FINGER, closure 0-100 %, state 0-3."""
    return _gripper_feedback(ctx, "right")


def _refused(ctx: Context, name: str, payload: bytes, code: str, field: str) -> str:
    with ctx.still(name):
        ev = ctx.put_raw(name, payload)
    if ev.code != code or ev.field != field:
        raise CheckFailed(f"{name}: event [{ev.code}] field {ev.field!r}; {code} {field}")
    return f"[{ev.code}] {ev.message}"


@check("hands.refuse_hand_range", f"{H} (position [0, 100] %)")
def refuse_hand_range(ctx: Context) -> str:
    """A hand position of 150 % is refused naming the value; nothing moves."""
    payload = b'{"name": ["INDEX MCP"], "mode": 0, "value": [150]}'
    return _refused(ctx, "/control/hand/left", payload, "out_of_range", "value[0]")


@check("hands.refuse_hand_joint", f"{H}; ruling 2 (hand joint names)")
def refuse_hand_joint(ctx: Context) -> str:
    """A hand joint the document does not name is refused naming it; nothing moves."""
    payload = b'{"name": ["PINKY"], "mode": 0, "value": [10]}'
    return _refused(ctx, "/control/hand/right", payload, "unknown_name", "name[0]")


@check("hands.refuse_gripper_range", f"{H} (closure [0, 100] %)")
def refuse_gripper_range(ctx: Context) -> str:
    """A gripper closure of -5 % is refused naming the value; nothing moves."""
    return _refused(
        ctx, "/control/gripper/left", b'{"position": [-5]}', "out_of_range", "position[0]"
    )


def _close_and_back(ctx: Context, side: str) -> str:
    hand, gripper = fitted(ctx, "hand", side), fitted(ctx, "gripper", side)
    if not hand and not gripper:
        ctx.need_motion(f"/control/hand/{side}", f"/control/gripper/{side}")
        raise Skip(f"neither a hand nor a gripper is fitted on the {side} arm (state UNKNOWN)")
    tool: Any = getattr(ctx.robot, f"{side}_{'hand' if hand else 'gripper'}")
    kind = "hand" if hand else "gripper"
    ctx.need_motion(f"/control/{kind}/{side}")
    msg = ctx.robot.next(f"/feedback/{kind}/{side}", timeout=ctx.options.timeout)
    start = np.array(msg.position)
    target = np.where(start < 50, start + STEP, start - STEP)
    t = ctx.options.timeout
    feedback = f"/feedback/{kind}/{side}"

    def error(goal: np.ndarray) -> float:
        m = ctx.robot.next(feedback, timeout=t)
        return float(np.max(np.abs(np.array(m.position) - goal)))

    def reached(goal: np.ndarray) -> bool:
        return error(goal) <= REACHED

    for goal, what in ((target, "closing"), (start, "opening back")):
        tool.set(goal.tolist() if hand else float(goal[0]), tol=REACHED / 2)
        # within the tolerance by a deadline, not the SDK's wall-clock settling time
        if not poll(functools.partial(reached, goal), time.monotonic() + t):
            raise CheckFailed(f"{side} {kind}: {error(goal):.1f} % from the target {what}")
    return f"{side} {kind} {STEP:g} % and back to within {REACHED:g} %"


@check("hands.move_left", f"{H} (position mode)", motion=True)
def move_left(ctx: Context) -> str:
    """The left hand or gripper, whichever is fitted, closes 10 % and opens back."""
    return _close_and_back(ctx, "left")


@check("hands.move_right", f"{H} (position mode)", motion=True)
def move_right(ctx: Context) -> str:
    """The right hand or gripper, whichever is fitted, closes 10 % and opens back."""
    return _close_and_back(ctx, "right")
