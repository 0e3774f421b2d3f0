"""Section 1, low-level joints: the joint feedback's names, units and ranges, refusals of
bad joint commands, and (with ``--allow-motion``) the neck and the waist moved through
``/control/joint_position`` and back."""

from __future__ import annotations

import functools
import time
from typing import Any, Final

import numpy as np

from schemas import JOINT_NAMES
from schemas.joints import EFFORT_RANGE, POSITION_RANGE, VELOCITY_RANGE

from .context import Context, poll
from .fields import finite_within, length, messages
from .registry import CheckFailed, Skip, check

J = "1. Low-level joints"
FEEDBACK = "/feedback/joint"
COMMAND = "/control/joint_position"
#: rad a joint may stand beyond the robot description's range (tracking, sensor noise)
LIMIT_TOL: Final = 0.02
#: rad a small move goes, and how near its target and its start it must end
STEP: Final = 0.05
REACHED: Final = 0.01


@check("joints.feedback_names", J)
def feedback_names(ctx: Context) -> str:
    """/feedback/joint names the 20 joints in the document's order, with 20 positions,
    velocities and efforts."""
    ctx.need(FEEDBACK)
    for m in messages(ctx.sample(FEEDBACK)):
        if tuple(m.name) != JOINT_NAMES:
            raise CheckFailed(f"{FEEDBACK}: name is {m.name}, the document {list(JOINT_NAMES)}")
        for f in ("position", "velocity", "effort"):
            length(FEEDBACK, f, getattr(m, f), 20)
    return "20 joints in the document's order"


@check("joints.feedback_ranges", f"{J} (position, velocity [-pi, pi], effort [-100, 100])")
def feedback_ranges(ctx: Context) -> str:
    """Every joint feedback is finite and within the document's ranges: position and
    velocity [-pi, pi] rad (rad/s), effort [-100, 100] Nm."""
    ctx.need(FEEDBACK)
    ms = messages(ctx.sample(FEEDBACK))
    for m in ms:
        finite_within(FEEDBACK, "position", m.position, *POSITION_RANGE, "rad")
        finite_within(FEEDBACK, "velocity", m.velocity, *VELOCITY_RANGE, "rad/s")
        finite_within(FEEDBACK, "effort", m.effort, *EFFORT_RANGE, "Nm")
    return f"{len(ms)} messages in range"


@check("joints.limits", f"{J}; the robot's own joint limits (its URDF)")
def limits(ctx: Context) -> str:
    """Every joint stands within its own limits, as the URDF the gateway serves says
    (within 0.02 rad)."""
    ctx.need(FEEDBACK)
    ranges = ctx.joint_limits()
    if not ranges:
        raise Skip(f"{ctx.limits_source}: only the document's ranges are checked")
    ms = messages(ctx.sample(FEEDBACK))
    for m in ms:
        for n, q in zip(m.name, m.position, strict=False):
            lo, hi = ranges.get(n, POSITION_RANGE)
            if not lo - LIMIT_TOL <= q <= hi + LIMIT_TOL:
                raise CheckFailed(f"{FEEDBACK}: {n} at {q:.4f} rad, its range [{lo}, {hi}]")
    return f"{len(ms)} messages within the limits of {ctx.limits_source}"


def _refused(ctx: Context, payload: bytes, code: str, field: str) -> str:
    with ctx.still(f"{COMMAND} {payload.decode()}"):
        ev = ctx.put_raw(COMMAND, payload)
    if ev.code != code or ev.field != field:
        raise CheckFailed(
            f"{payload.decode()}: event [{ev.code}] field {ev.field!r}; {code} {field} expected"
        )
    return f"[{ev.code}] {ev.message}"


@check("joints.refuse_unknown_joint", J)
def refuse_unknown_joint(ctx: Context) -> str:
    """A joint command naming no joint of the robot is refused naming the field; nothing
    moves."""
    return _refused(ctx, b'{"name": ["NECK9"], "position": [0.0]}', "unknown_name", "name[0]")


@check("joints.refuse_out_of_range", f"{J} (position [-pi, pi])")
def refuse_out_of_range(ctx: Context) -> str:
    """A joint target outside [-pi, pi] rad is refused naming the value; nothing moves."""
    return _refused(ctx, b'{"name": ["NECK1"], "position": [4.0]}', "out_of_range", "position[0]")


@check("joints.refuse_wrong_type", J)
def refuse_wrong_type(ctx: Context) -> str:
    """A joint target of the wrong type (text for a number) is refused; nothing moves."""
    with ctx.still(COMMAND):
        ev = ctx.put_raw(COMMAND, b'{"name": ["NECK1"], "position": ["up"]}')
    if ev.code != "wrong_type" or not ev.field.startswith("position"):
        raise CheckFailed(f"event [{ev.code}] field {ev.field!r}; wrong_type position expected")
    return f"[{ev.code}] {ev.message}"


# --- motion -----------------------------------------------------------------------------


def step_inward(ctx: Context, q: float, joint: str, step: float = STEP) -> float:
    """``q`` moved by ``step`` towards the middle of the joint's range (the robot's
    URDF), or towards 0 where the gateway serves no URDF (0 is within every joint's
    range, so the way there is too)."""
    lo, hi = ctx.joint_limits().get(joint, (0.0, 0.0))
    return q + step if q < (lo + hi) / 2 else q - step


def _there_and_back(ctx: Context, part: Any, label: str) -> str:
    ctx.need_motion(COMMAND, FEEDBACK)
    start = np.array(part.q)
    target = np.array([step_inward(ctx, q, n) for q, n in zip(start, part.joints, strict=True)])
    t = ctx.options.timeout
    idx = [JOINT_NAMES.index(n) for n in part.joints]

    def error(goal: np.ndarray) -> float:
        m = ctx.robot.next(FEEDBACK, timeout=t)
        return float(np.max(np.abs(np.array([m.position[i] for i in idx]) - goal)))

    def reached(goal: np.ndarray) -> bool:
        return error(goal) <= REACHED

    for goal, what in ((target, "out"), (start, "back")):
        part.move_joint(goal, tol=REACHED / 2)
        # the feedback within the tolerance, by a deadline: a loaded machine may stall
        # the robot's clock longer than the SDK's "stopped short" settling time
        if not poll(functools.partial(reached, goal), time.monotonic() + t):
            raise CheckFailed(f"{label}: {error(goal):.4f} rad from the target going {what}")
    return f"{', '.join(part.joints)} by {STEP} rad and back to within {REACHED} rad"


@check("joints.neck", f"{J}; ruling 3 (the neck moves through joint_position)", motion=True)
def neck(ctx: Context) -> str:
    """The neck (NECK1, NECK2) moves 0.05 rad through /control/joint_position and back."""
    return _there_and_back(ctx, ctx.robot.neck, "neck")


@check("joints.waist", f"{J}; ruling 3 (WAIST moves through joint_position)", motion=True)
def waist(ctx: Context) -> str:
    """The waist moves 0.05 rad through /control/joint_position and back."""
    return _there_and_back(ctx, ctx.robot.waist, "waist")
