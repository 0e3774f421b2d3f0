"""Section 4, the mobile base: odometry and the swerve modules' feedback, refusals of bad
base commands, and (with ``--allow-base``) a short slow drive forward and back and the
``cmd_vel`` watchdog's stop. Distances and the watchdog's delay are measured on
odometry, in the robot's time."""

from __future__ import annotations

import math
import time
from typing import Any, Final

from .context import Context, poll, stamp_ns
from .fields import finite_within, frame, length, messages, ros_quaternion
from .registry import CheckFailed, check

B = "4. Mobile base"
ODOM = "/feedback/odom"
MOTORS = "/feedback/omni_chassis_motors"
CMD_VEL = "/control/cmd_vel"
#: m/s of the drive, robot seconds each way, and how near the start it must come back
SPEED: Final = 0.1
DRIVE_S: Final = 1.0
BACK_TOL: Final = 0.03
#: robot seconds within which a base without commands must be at rest (the watchdog)
WATCHDOG_S: Final = 1.5
REST: Final = 0.01


@check("base.odom", f"{B} (nav_msgs/Odometry, frame odom, child base_footprint)")
def odom(ctx: Context) -> str:
    """Odometry is in frame odom with child base_footprint, a unit quaternion (x, y, z,
    w), 36-value covariances and a twist within [-1, 1]."""
    ctx.need(ODOM)
    ms = messages(ctx.sample(ODOM))
    for m in ms:
        frame(ODOM, m, "odom")
        if m.child_frame_id != "base_footprint":
            raise CheckFailed(f"{ODOM}: child_frame_id {m.child_frame_id!r}, not base_footprint")
        ros_quaternion(ODOM, "pose.pose.orientation", m.pose.pose.orientation)
        length(ODOM, "pose.covariance", m.pose.covariance, 36)
        length(ODOM, "twist.covariance", m.twist.covariance, 36)
        tw = m.twist.twist
        finite_within(ODOM, "twist.twist", (tw.linear.x, tw.angular.z), -1.0, 1.0)
    return f"{len(ms)} messages"


@check("base.modules", f"{B} (steering [-pi/2, pi/2] rad, speed [-1, 1] m/s)")
def modules(ctx: Context) -> str:
    """The four swerve modules report steering within [-pi/2, pi/2] rad and speeds
    within [-1, 1] m/s."""
    ctx.need(MOTORS)
    ms = messages(ctx.sample(MOTORS))
    for m in ms:
        length(MOTORS, "position", m.position, 4)
        length(MOTORS, "speed", m.speed, 4)
        finite_within(MOTORS, "position", m.position, -math.pi / 2 - 1e-3, math.pi / 2 + 1e-3)
        finite_within(MOTORS, "speed", m.speed, -1.0, 1.0, "m/s")
    return f"{len(ms)} messages in range"


def _refused(ctx: Context, name: str, payload: bytes, code: str, field: str) -> str:
    before = ctx.robot.next(ODOM, timeout=ctx.options.timeout) if ctx.available(ODOM) else None
    ev = ctx.put_raw(name, payload)
    if ev.code != code or ev.field != field:
        raise CheckFailed(f"{name}: event [{ev.code}] field {ev.field!r}; {code} {field}")
    if before is not None:
        after = ctx.robot.next(ODOM, timeout=ctx.options.timeout)
        if abs(after.twist.twist.linear.x) > REST + abs(before.twist.twist.linear.x):
            raise CheckFailed(f"{name}: the base moved after a refused command")
    return f"[{ev.code}] {ev.message}"


@check("base.refuse_cmd_vel", f"{B} (cmd_vel linear.x, angular.z in [-1, 1])")
def refuse_cmd_vel(ctx: Context) -> str:
    """A cmd_vel of 4 rad/s is refused naming angular.z; the base does not move."""
    return _refused(ctx, CMD_VEL, b'{"angular": {"z": 4.0}}', "out_of_range", "angular.z")


@check("base.refuse_modules", f"{B} (module steering [-pi/2, pi/2])")
def refuse_modules(ctx: Context) -> str:
    """A module command steering past pi/2 is refused naming it; the base does not move."""
    payload = b'{"position": [2.0, 0, 0, 0], "speed": [0, 0, 0, 0]}'
    return _refused(ctx, "/control/omni_chassis", payload, "out_of_range", "position[0]")


# --- base motion ------------------------------------------------------------------------


def _pose(msg: Any) -> tuple[float, float, float]:
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return p.x, p.y, math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _drive(ctx: Context, vx: float, seconds: float) -> Any:
    """Send cmd_vel at 10 Hz of robot time for ``seconds`` of it, paced by odometry."""
    with ctx.robot.subscribe(ODOM, keep=1) as sub:
        first = sub.wait(ctx.options.timeout)
        t0 = last = stamp_ns(first)
        while True:
            msg = sub.wait(ctx.options.timeout)
            now = stamp_ns(msg)
            if now - t0 >= seconds * 1e9:
                return msg
            if now - last >= 0.1e9 or last == t0:
                ctx.robot.publish(CMD_VEL, {"linear": {"x": vx}})
                last = now


def _drive_back(ctx: Context, start: tuple[float, float, float], limit_s: float) -> None:
    """Drive backwards at SPEED, paced by odometry at 10 Hz of robot time, until the base
    is no longer ahead of ``start`` along its heading (or ``limit_s`` of robot time).

    Closed on odometry rather than timed: through a gateway in front of the robot, on a
    loaded machine, commands and odometry arrive late by tens of ms and a timed drive
    back does not undo a timed drive out (the two meet the base's cmd_vel watchdog at
    different moments); the robot's own accuracy is what this asks about."""
    cos, sin = math.cos(start[2]), math.sin(start[2])
    with ctx.robot.subscribe(ODOM, keep=1) as sub:
        t0 = last = 0
        while True:
            msg = sub.wait(ctx.options.timeout)
            now = stamp_ns(msg)
            t0 = t0 or now
            x, y, _ = _pose(msg)
            ahead = (x - start[0]) * cos + (y - start[1]) * sin
            if ahead <= 0.005 or now - t0 >= limit_s * 1e9:
                return
            if now - last >= 0.1e9:
                # slower as it nears the start (1/s of what is left, 1 cm/s at least): what
                # it covers while odometry and the command cross a laggy hop shrinks with
                # it (5.5 cm past the start at full speed through the front gateway)
                v = max(0.01, min(SPEED, 1.0 * ahead))
                ctx.robot.publish(CMD_VEL, {"linear": {"x": -v}})
                last = now


def _at_rest(ctx: Context, within_s: float) -> tuple[bool, float]:
    """Whether odometry says the base is at rest within ``within_s`` of robot time, and
    how long (robot time) it took."""
    with ctx.robot.subscribe(ODOM, keep=1) as sub:
        t0 = stamp_ns(sub.wait(ctx.options.timeout))
        deadline = time.monotonic() + 4 * ctx.options.timeout
        while time.monotonic() < deadline:
            m = sub.wait(ctx.options.timeout)
            dt = (stamp_ns(m) - t0) * 1e-9
            tw = m.twist.twist
            if abs(tw.linear.x) < REST and abs(tw.angular.z) < REST:
                return True, dt
            if dt > within_s:
                return False, dt
    return False, float("nan")


@check("base.drive", f"{B} (cmd_vel)", base=True)
def drive(ctx: Context) -> str:
    """The base drives forward at 0.1 m/s for 1 s of robot time, then back at the same
    speed until odometry says it is where it started, ending within 3 cm of it."""
    ctx.need_motion(CMD_VEL, ODOM)
    start = _pose(ctx.robot.next(ODOM, timeout=ctx.options.timeout))
    try:
        _drive(ctx, SPEED, DRIVE_S)
        ctx.robot.publish(CMD_VEL, {})
        _at_rest(ctx, WATCHDOG_S)
        mid = _pose(ctx.robot.next(ODOM, timeout=ctx.options.timeout))
        _drive_back(ctx, start, 6 * DRIVE_S)
    finally:
        ctx.robot.publish(CMD_VEL, {})
    _at_rest(ctx, WATCHDOG_S)
    end = _pose(ctx.robot.next(ODOM, timeout=ctx.options.timeout))
    out = math.hypot(mid[0] - start[0], mid[1] - start[1])
    back = math.hypot(end[0] - start[0], end[1] - start[1])
    if not 0.5 * SPEED * DRIVE_S <= out <= 1.5 * SPEED * DRIVE_S:
        raise CheckFailed(f"drove {out * 100:.1f} cm at {SPEED} m/s for {DRIVE_S} s")
    if back > BACK_TOL:
        raise CheckFailed(f"ended {back * 100:.1f} cm from the start after driving back")
    return f"{out * 100:.1f} cm out, back to within {back * 100:.1f} cm"


@check("base.watchdog", f"{B} (cmd_vel watchdog: the base stops without commands)", base=True)
def watchdog(ctx: Context) -> str:
    """After one cmd_vel and no more, the base comes to rest within 1.5 s of robot time;
    then it drives back to where it was."""
    ctx.need_motion(CMD_VEL, ODOM)
    start = _pose(ctx.robot.next(ODOM, timeout=ctx.options.timeout))
    ctx.robot.publish(CMD_VEL, {"linear": {"x": SPEED}})
    moving = poll(
        lambda: ctx.robot.next(ODOM, timeout=ctx.options.timeout).twist.twist.linear.x > REST,
        time.monotonic() + ctx.options.timeout,
    )
    stopped, took = _at_rest(ctx, WATCHDOG_S)
    if not stopped:
        ctx.robot.publish(CMD_VEL, {})
        raise CheckFailed(f"still moving {took:.2f} s (robot time) after the only cmd_vel")
    mid = _pose(ctx.robot.next(ODOM, timeout=ctx.options.timeout))
    went = math.hypot(mid[0] - start[0], mid[1] - start[1])
    if went > 0.005:
        try:
            _drive(ctx, -SPEED, went / SPEED)
        finally:
            ctx.robot.publish(CMD_VEL, {})
        _at_rest(ctx, WATCHDOG_S)
    if not moving:
        raise CheckFailed("the base did not move on a cmd_vel of 0.1 m/s")
    return f"at rest {took:.2f} s (robot time) after the last cmd_vel, {went * 100:.1f} cm on"
