"""Motions of the whole-body action: what each MoveRobot goal does, cycle by cycle.

Each motion writes the controller's joint reference (position, velocity, acceleration)
for the joints it moves. Planning (``plan``) happens off the control loop, when the goal
arrives, from the state the motion will start in: an unreachable, singular or
out-of-limits motion is refused there, before anything moves. ``start`` and ``step`` run
on the loop and allocate little.

* :class:`JointMove`: a time-synchronised, jerk-limited Ruckig trajectory to joint
  targets.
* :class:`LineMove`: the tool frames of one or both arms along straight lines, with
  orientation interpolated on SO(3) (R(s) = R0 exp(s log(R0^T R1))), on a jerk-limited
  time law s(t) in [0, 1]; damped least-squares IK every cycle tracks the path.
* :class:`TorsoLine`: the torso pose [x, z, ry] along a straight line, closed-form IK.
* :class:`Stream`: an open joint or end-effector stream; frames are tracked online.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from ruckig import InputParameter, Result, Ruckig, Trajectory

from schemas import JOINT_NAMES, MOTION_GROUPS

from .kinematics import ARM_IDX, TORSO_IDX, Kinematics, pose_to_se3
from .limits import Limits

GROUP_IDX = {
    g: np.array([JOINT_NAMES.index(n) for n in names]) for g, names in MOTION_GROUPS.items()
}
LINE_SPEED = 0.5  # m/s, tool speed at SpeedRatio 1
LINE_ROT_SPEED = 1.5  # rad/s


class MotionError(Exception):
    """A motion that cannot be done; the message says why."""


@dataclass
class Reference:
    """The controller's joint reference, written by the active motion each cycle."""

    q: np.ndarray
    qd: np.ndarray = field(default_factory=lambda: np.zeros(len(JOINT_NAMES)))
    qdd: np.ndarray = field(default_factory=lambda: np.zeros(len(JOINT_NAMES)))


class Motion:
    """A queued motion: its id, its state, and the event its goal waits on."""

    kind = "motion"

    def __init__(self, request_id: int, group: str) -> None:
        self.request_id = request_id
        self.group = group
        self.idx = GROUP_IDX[group]
        self.progress = 0.0
        self.state = "queued"
        self.success = False
        self.message = ""
        self.done = threading.Event()
        self.start_q: np.ndarray | None = None
        self.final_q: np.ndarray | None = None

    def plan(self, q0: np.ndarray, lim: Limits, kin: Kinematics) -> None:
        self.start_q = q0.copy()
        self.final_q = q0.copy()

    def start(self, t: float, ref: Reference, lim: Limits, kin: Kinematics) -> None:
        self.state = "running"

    def step(self, t: float, dt: float, ref: Reference, kin: Kinematics) -> bool:
        return True

    def finish(self, success: bool, message: str = "") -> None:
        if self.done.is_set():
            return
        self.success, self.message = success, message
        self.state = "succeeded" if success else "failed"
        if success:
            self.progress = 1.0
        self.done.set()


def _check_limits(q: np.ndarray, idx: np.ndarray, lim: Limits, what: str) -> None:
    for k, j in enumerate(idx):
        if not lim.lower[j] - 1e-9 <= q[j] <= lim.upper[j] + 1e-9:
            raise MotionError(
                f"{what}[{k}]: {q[j]:.4f} rad is beyond {JOINT_NAMES[j]}'s "
                f"limits [{lim.lower[j]:.3f}, {lim.upper[j]:.3f}] rad"
            )


def check_holdable(q: np.ndarray, lim: Limits, kin: Kinematics, what: str) -> None:
    """The motors must hold the robot still at ``q`` within 90 % of their torque limits
    (so a fault can still be stopped): g(q) is the torque standing still takes."""
    g = kin.gravity(q)
    over = np.abs(g) - 0.9 * lim.effort
    j = int(np.argmax(over))
    if over[j] > 0:
        raise MotionError(
            f"{what}: holding it takes {abs(g[j]):.0f} Nm on {JOINT_NAMES[j]}, "
            f"more than 90 % of its {lim.effort[j]:.0f} Nm limit"
        )


def _offline(
    n: int,
    q0: np.ndarray,
    v0: np.ndarray,
    a0: np.ndarray,
    q1: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
) -> Trajectory:
    inp = InputParameter(n)
    inp.current_position = q0.tolist()
    inp.current_velocity = v0.tolist()
    inp.current_acceleration = a0.tolist()
    inp.target_position = q1.tolist()
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = vmax.tolist()
    inp.max_acceleration = amax.tolist()
    inp.max_jerk = jmax.tolist()
    traj = Trajectory(n)
    res = Ruckig(n).calculate(inp, traj)
    if res not in (Result.Working, Result.Finished):
        raise MotionError(f"no trajectory within the limits (Ruckig: {res})")
    return traj


class JointMove(Motion):
    kind = "MoveJoint"

    def __init__(self, request_id: int, group: str, target: list[float]) -> None:
        super().__init__(request_id, group)
        self.target = np.asarray(target, dtype=float)

    def plan(self, q0: np.ndarray, lim: Limits, kin: Kinematics) -> None:
        q1 = q0.copy()
        q1[self.idx] = self.target
        _check_limits(q1, self.idx, lim, "target")
        check_holdable(q1, lim, kin, "target")
        self.start_q, self.final_q = q0.copy(), q1

    def start(self, t: float, ref: Reference, lim: Limits, kin: Kinematics) -> None:
        super().start(t, ref, lim, kin)
        i = self.idx
        self._traj = _offline(
            len(i),
            ref.q[i],
            ref.qd[i],
            ref.qdd[i],
            self.target,
            lim.velocity[i],
            lim.acceleration[i],
            lim.jerk[i],
        )
        self._t0 = t
        self.duration = self._traj.duration

    def step(self, t: float, dt: float, ref: Reference, kin: Kinematics) -> bool:
        tau = t - self._t0
        p, v, a = self._traj.at_time(min(tau, self.duration))
        ref.q[self.idx], ref.qd[self.idx], ref.qdd[self.idx] = p, v, a
        self.progress = min(1.0, tau / self.duration) if self.duration > 0 else 1.0
        return tau >= self.duration


def _interp(T0: pin.SE3, T1: pin.SE3, s: float) -> pin.SE3:
    R = T0.rotation @ pin.exp3(s * pin.log3(T0.rotation.T @ T1.rotation))
    return pin.SE3(R, T0.translation + s * (T1.translation - T0.translation))


class _PathMotion(Motion):
    """Shared time law: s(t) from 0 to 1, jerk-limited, within speed limits."""

    samples: np.ndarray  # joint angles along the path (N x 20)

    def _time_law(self, lim: Limits, length: float, angle: float, speed_ratio: float) -> None:
        dq_ds = np.max(np.abs(np.diff(self.samples, axis=0)), axis=0) * (len(self.samples) - 1)
        cand = [np.inf]
        moving = dq_ds > 1e-9
        if np.any(moving):
            cand.append(float(np.min(lim.velocity[moving] / dq_ds[moving])))
        if length > 1e-9:
            cand.append(LINE_SPEED * speed_ratio / length)
        if angle > 1e-9:
            cand.append(LINE_ROT_SPEED * speed_ratio / angle)
        v = min(cand)
        if not math.isfinite(v):
            v = 1.0
        self._s_limits = (v, 4.0 * v * max(speed_ratio, 0.05), 40.0 * v * max(speed_ratio, 0.05))

    def start(self, t: float, ref: Reference, lim: Limits, kin: Kinematics) -> None:
        super().start(t, ref, lim, kin)
        v, a, j = self._s_limits
        self._traj = _offline(
            1,
            np.zeros(1),
            np.zeros(1),
            np.zeros(1),
            np.ones(1),
            np.array([v]),
            np.array([a]),
            np.array([j]),
        )
        self._t0 = t
        self.duration = self._traj.duration
        self._prev = ref.q.copy()

    def _s(self, t: float) -> tuple[float, bool]:
        tau = t - self._t0
        p, _, _ = self._traj.at_time(min(tau, self.duration))
        self.progress = min(1.0, tau / self.duration) if self.duration > 0 else 1.0
        return float(p[0]), tau >= self.duration


class LineMove(_PathMotion):
    kind = "MoveLine"
    PATH_SAMPLES = 40

    def __init__(
        self, request_id: int, group: str, target: list[float], speed_ratio: float
    ) -> None:
        super().__init__(request_id, group)
        sides = {"Primary": ("left",), "Secondary": ("right",), "BothArms": ("left", "right")}
        self.sides = sides[group]
        self.targets = {s: pose_to_se3(target[7 * k : 7 * k + 7]) for k, s in enumerate(self.sides)}
        self.speed_ratio = speed_ratio

    def plan(self, q0: np.ndarray, lim: Limits, kin: Kinematics) -> None:
        kin.forward(q0)
        self.starts = {s: kin.tool_se3(s).copy() for s in self.sides}
        for side in self.sides:  # beyond the workspace: say so, before any IK
            # (the line's farthest point from the shoulder is one of its ends)
            d = float(np.linalg.norm(self.targets[side].translation - kin.shoulder(side)))
            if d > kin.reach(side):
                raise MotionError(
                    f"target: the {side} tool target is out of reach: {d:.3f} m from the "
                    f"shoulder, the arm reaches at most {kin.reach(side):.3f} m"
                )
        n = self.PATH_SAMPLES
        q = q0.copy()
        out = np.empty((n + 1, len(JOINT_NAMES)))
        out[0] = q0
        for k in range(1, n + 1):
            s = k / n
            for side in self.sides:
                res = kin.ik(
                    q, side, _interp(self.starts[side], self.targets[side], s), iters=30, tol=2e-5
                )
                where = f"at {100 * s:.0f} % of the line"
                if res.error > 1e-4 or res.rot_error > 1e-3:
                    raise MotionError(
                        f"target: the {side} tool cannot follow the line: "
                        f"{1000 * res.error:.1f} mm off {where} (out of reach "
                        "or joint limits)"
                    )
                if res.sigma_min < 0.02:
                    raise MotionError(
                        f"target: the {side} arm is singular {where} "
                        f"(smallest singular value {res.sigma_min:.3f})"
                    )
                jump = np.max(np.abs(res.q[ARM_IDX[side]] - q[ARM_IDX[side]]))
                if jump > 0.25:
                    raise MotionError(
                        f"target: the {side} arm would flip {where} ({jump:.2f} rad in one step)"
                    )
                q = res.q
            out[k] = q
        self.samples = out
        check_holdable(q, lim, kin, "target")
        self.start_q, self.final_q = q0.copy(), q.copy()
        length = max(
            float(np.linalg.norm(self.targets[s].translation - self.starts[s].translation))
            for s in self.sides
        )
        angle = max(
            float(np.linalg.norm(pin.log3(self.starts[s].rotation.T @ self.targets[s].rotation)))
            for s in self.sides
        )
        self._time_law(lim, length, angle, self.speed_ratio)

    def step(self, t: float, dt: float, ref: Reference, kin: Kinematics) -> bool:
        s, finished = self._s(t)
        prev = self._prev
        prev[:] = ref.q
        targets = {side: _interp(self.starts[side], self.targets[side], s) for side in self.sides}
        for _ in range(3 if finished else 1):
            kin.ik_steps(ref.q, targets)
        ref.qd[self.idx] = (ref.q[self.idx] - prev[self.idx]) / dt
        ref.qdd[self.idx] = 0.0
        if finished:
            ref.qd[self.idx] = 0.0
        return finished


class TorsoLine(_PathMotion):
    kind = "MoveLine"
    PATH_SAMPLES = 40

    def __init__(self, request_id: int, target: list[float], speed_ratio: float) -> None:
        super().__init__(request_id, "Torso")
        self.target = np.asarray(target, dtype=float)
        self.speed_ratio = speed_ratio

    def plan(self, q0: np.ndarray, lim: Limits, kin: Kinematics) -> None:
        self.start_pose = np.asarray(kin.torso_pose(q0))
        n = self.PATH_SAMPLES
        out = np.repeat(q0[None, :], n + 1, axis=0)
        near = q0[TORSO_IDX].copy()
        for k in range(1, n + 1):
            p = self.start_pose + (k / n) * (self.target - self.start_pose)
            sol = kin.torso_ik(float(p[0]), float(p[1]), float(p[2]), near)
            if sol is None:
                raise MotionError(
                    f"target: torso pose [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] "
                    f"at {100 * k / n:.0f} % of the line is out of reach"
                )
            if np.max(np.abs(sol - near)) > 0.25:
                raise MotionError("target: the torso would flip along the line")
            out[k, TORSO_IDX] = near = sol
        self.samples = out
        for k in range(0, n + 1, 4):
            check_holdable(out[k], lim, kin, f"target (at {100 * k / n:.0f} % of the line)")
        self.start_q, self.final_q = q0.copy(), out[-1].copy()
        d = self.target - self.start_pose
        self._time_law(lim, float(np.hypot(d[0], d[1])), abs(float(d[2])), self.speed_ratio)

    def step(self, t: float, dt: float, ref: Reference, kin: Kinematics) -> bool:
        s, finished = self._s(t)
        p = self.start_pose + s * (self.target - self.start_pose)
        sol = kin.torso_ik(float(p[0]), float(p[1]), float(p[2]), ref.q[TORSO_IDX])
        if sol is not None:
            ref.qd[TORSO_IDX] = (sol - ref.q[TORSO_IDX]) / dt
            ref.q[TORSO_IDX] = sol
        ref.qdd[TORSO_IDX] = 0.0
        if finished:
            ref.qd[TORSO_IDX] = 0.0
        return finished


class Stream(Motion):
    """An open stream: its goal succeeds when it opens; frames set the tracker's target."""

    def __init__(self, request_id: int, group: str, ee: bool, watchdog: float) -> None:
        super().__init__(request_id, group)
        self.kind = "StartEEPoseStreaming" if ee else "StartJointStreaming"
        self.ee = ee
        self.watchdog = watchdog
        self.last_frame = 0.0
        self.frames = 0
        self.closed = ""  # why the stream ended
        self.prev_target: np.ndarray | None = None  # the last frame's joint target
        self.prev_t = 0.0
        self.period = 0.0  # running mean of the frame spacing, s
        self.prev_q: np.ndarray | None = None  # the last EE frame's IK solution

    def expected_length(self) -> int:
        if self.ee:
            return 14 if self.group == "BothArms" else 7
        return len(self.idx)

    def start(self, t: float, ref: Reference, lim: Limits, kin: Kinematics) -> None:
        super().start(t, ref, lim, kin)
        self.state = "streaming"
        self.last_frame = t
        self.finish(True, "stream open")
        self.done_streaming = threading.Event()
