"""The controller core: the 1 kHz cycle from joint state to joint torques.

Each cycle (:meth:`Controller.update`): apply what arrived from clients since the last
cycle, check safety, let the active motion (or the online tracker) write the joint
reference, and turn reference and state into torques for the run mode:

* position: computed torque, tau = M (qdd_r + Kp (q_r - q) + Kd (qd_r - qd)) + h(q, qd)
* joint impedance (arms): tau = K (q_r - q) - D qd + g(q)
* drag (arms): tau = g(q) - D_drag qd: gravity compensated, lightly damped
* Cartesian impedance (arms): tau = J^T (K_x e - D_x xdot) + g(q) + N (k_n (q_home - q)
  - d_n qd), with e the tool pose error to the reference's forward kinematics
* sleep: motors disabled (the backend's brakes hold the joints)

The torso and neck stay in position control in every mode but sleep. Torques are
clamped to the effort limits scaled by the safety level. Faults (collision from the
momentum observer, tracking error, velocity error) stop the robot where it is, hold it,
and put the state in Error until ClearError.

Commands come from other threads (Zenoh, action goals) through :meth:`submit` and the
``command_*`` methods; they are checked there and handed to the loop through a lock
held only to swap small objects, never while computing.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from ruckig import (
    ControlInterface,
    InputParameter,
    OutputParameter,
    Result,
    Ruckig,
    Synchronization,
)

from schemas import JOINT_INDEX, JOINT_NAMES, CommandError

from .kinematics import ARM_IDX, ARMS, Kinematics, pose_error, pose_to_se3
from .limits import Limits
from .motions import (
    JointMove,
    LineMove,
    Motion,
    MotionError,
    Reference,
    Stream,
    TorsoLine,
)
from .observer import MomentumObserver
from .thermal import ThermalModel

N: Final = 20
ARM_JOINTS: Final = np.concatenate([ARM_IDX["left"], ARM_IDX["right"]])
BODY_JOINTS: Final = np.array([i for i in range(N) if i not in set(ARM_JOINTS.tolist())])
#: Collision thresholds on the external torque estimate at SafeLevel 0.5 (Nm).
COLLISION_NM: Final = np.array([40, 40, 40, 30, 5, 5] + [12, 12, 10, 10, 4, 4, 4] * 2, float)
TRACKING_RAD: Final = 0.15  # position error that is a fault (code 20), at SafeLevel 0.5
VELOCITY_RAD_S: Final = 1.0  # velocity error that is a fault (code 10)
INIT_S: Final = 0.05  # motors reach OP this long after start
DEFAULT_STIFFNESS: Final = np.array([150, 150, 100, 100, 30, 30, 30] * 2, float)
DEFAULT_DAMPING: Final = np.array([10, 10, 8, 8, 2, 2, 2] * 2, float)
DRAG_DAMPING: Final = 2.0  # Nm s/rad
THERMAL_EVERY: Final = 10  # cycles between thermal model updates


@dataclass(frozen=True)
class Ticket:
    """A goal's place in line: its request id, its planning turn, the stop epoch."""

    request_id: int
    seq: int
    epoch: int


@dataclass
class State:
    """A snapshot for the feedback topics, copied out of the loop."""

    time: float = 0.0
    q: np.ndarray = field(default_factory=lambda: np.zeros(N))
    qd: np.ndarray = field(default_factory=lambda: np.zeros(N))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(N))
    status: str = "Init"
    run_mode: str = "Position"
    latest_queued_id: int = 0
    latest_finished_id: int = 0
    latest_errordrop_id: int = 0
    motor_status: list[str] = field(default_factory=lambda: ["OP"] * N)
    temperature: np.ndarray = field(default_factory=lambda: np.zeros(N))
    error_code: list[int] = field(default_factory=lambda: [0] * N)
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(12))
    ee_pose: list[float] = field(default_factory=list)
    torso_pose: list[float] = field(default_factory=list)
    error: str = ""


class Controller:
    """Owns the reference, the queue, the properties, the run mode and the faults."""

    def __init__(
        self,
        kin: Kinematics,
        limits: Limits,
        friction: np.ndarray,
        dt: float,
        q0: np.ndarray,
        stream_watchdog: float = 0.2,
    ) -> None:
        if not 1e-4 <= dt <= 0.01:
            raise ValueError(f"control period must be in [0.1, 10] ms, got {dt}")
        if stream_watchdog <= 0:
            raise ValueError("stream watchdog must be > 0 s")
        self.kin = kin
        self.base_limits = limits
        self.dt = dt
        self.stream_watchdog = stream_watchdog
        self.ref = Reference(q=q0.copy())
        self.speed_ratio = 1.0
        self.safe_level = 0.5
        self.limits = limits.scaled(1.0, 0.5)
        self.mode = "position"
        self.stiffness = DEFAULT_STIFFNESS.copy()
        self.damping = DEFAULT_DAMPING.copy()
        self.cart_stiffness = 500.0
        self.cart_damping_ratio = 0.7
        self.ids = itertools.count(1)
        self.latest_queued = self.latest_finished = self.latest_errordrop = 0
        self.queue: deque[Motion] = deque()
        self.active: Motion | None = None
        self.lock = threading.Lock()
        self.observer = MomentumObserver(N, 50.0, friction)
        self.thermal = ThermalModel(N)
        self.error = ""
        self.error_code = [0] * N
        self.status = "Init"
        self._t = 0.0
        self._start_t: float | None = None
        self._inbox: deque[Any] = deque()
        self._kp, self._kd = 2500.0, 100.0  # computed torque: omega_n = 50 rad/s, zeta = 1
        self._tau = np.zeros(N)
        self._acc = np.zeros(N)
        self._thermal_k = 0
        self._enabled = True
        self._cart_ref: dict[str, Any] = {}
        # online tracker for joint_position, streams, holding and stopping
        self._otg = Ruckig(N, dt)
        self._inp = InputParameter(N)
        # each joint tracks its own target as fast as it can: synchronising them would
        # slow every joint of a stream to the pace of the one with the most to do
        self._inp.synchronization = Synchronization.No
        self._out = OutputParameter(N)
        self._tracking = False
        self._stopper: Motion | None = None
        self._seq_next = self._seq_done = 0
        self._epoch = 0
        self._epoch_reason = ""
        self._plan_turn = threading.Condition()
        #: When a list: the wall time (perf_counter) at which each stream frame reached
        #: the loop, the cycle whose torques first use it (for bench/control.py).
        self.frame_applied: list[float] | None = None
        self._tls = threading.local()
        self._q = q0.copy()
        self._reset_tracker(stop=False)

    # --- helpers -------------------------------------------------------------------------

    def next_id(self) -> int:
        with self.lock:
            return next(self.ids)

    def _set_limits(self) -> None:
        self.limits = self.base_limits.scaled(self.speed_ratio, self.safe_level)
        lim = self.limits
        self._inp.max_velocity = lim.velocity.tolist()
        self._inp.max_acceleration = lim.acceleration.tolist()
        self._inp.max_jerk = lim.jerk.tolist()

    def _reset_tracker(self, stop: bool) -> None:
        """Seed the tracker from the reference; ``stop`` decelerates to rest within the
        limits (velocity interface), otherwise hold the reference position."""
        inp = self._inp
        inp.current_position = self.ref.q.tolist()
        inp.current_velocity = self.ref.qd.tolist()
        inp.current_acceleration = self.ref.qdd.tolist()
        inp.target_velocity = [0.0] * N
        inp.target_acceleration = [0.0] * N
        if stop:
            inp.control_interface = ControlInterface.Velocity
        else:
            inp.control_interface = ControlInterface.Position
            inp.target_position = self.ref.q.tolist()
        self._set_limits()
        self._tracking = stop or bool(np.any(np.abs(self.ref.qd) > 1e-9))

    def _track_to(
        self, idx: np.ndarray, target: np.ndarray, velocity: np.ndarray | None = None
    ) -> None:
        """Track ``target`` for the joints ``idx``, arriving with ``velocity`` (a stream's
        own pace, so the tracker follows it without stopping at every frame)."""
        inp = self._inp
        if inp.control_interface != ControlInterface.Position:
            inp.control_interface = ControlInterface.Position
            inp.target_position = self.ref.q.tolist()
            inp.target_velocity = [0.0] * N
        tp = list(inp.target_position)
        tv = list(inp.target_velocity)
        vmax = self.limits.velocity
        for k, j in enumerate(idx):
            tp[j] = float(target[k])
            v = 0.0 if velocity is None else float(velocity[k])
            tv[j] = max(-0.8 * vmax[j], min(0.8 * vmax[j], v))
        inp.target_position = tp
        inp.target_velocity = tv
        self._tracking = True

    def _stream_target(self, s: Stream, t: float, target: np.ndarray, finished: bool) -> None:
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
            self._track_to(s.idx, target)
        else:
            self._track_to(s.idx, target + vel * s.period, vel)

    def _check_ready(self, what: str) -> None:
        if self.status == "Error":
            raise CommandError(
                "",
                f"{what} refused: the robot is in Error ({self.error}); "
                "set_property ClearError first",
                "robot_error",
            )
        if self.mode == "sleep":
            raise CommandError(
                "", f'{what} refused: the robot sleeps (EnableSleep "0" wakes it)', "robot_asleep"
            )
        if self.mode == "drag":
            raise CommandError(
                "",
                f'{what} refused: the robot is in drag mode (EnableDrag "0" first)',
                "robot_in_drag",
            )

    # --- commands (any thread) -----------------------------------------------------------

    def _check_targets(self, idx: np.ndarray, values: np.ndarray) -> None:
        """Joint targets within each joint's own range (narrower than [-pi, pi])."""
        lim = self.limits
        for k, j in enumerate(idx):
            if not lim.lower[j] <= values[k] <= lim.upper[j]:
                raise CommandError(
                    f"position[{k}]",
                    f"{values[k]:.4f} rad is beyond {JOINT_NAMES[j]}'s limits "
                    f"[{lim.lower[j]:.3f}, {lim.upper[j]:.3f}] rad",
                    "out_of_range",
                )

    def command_joints(self, names: list[str], positions: list[float]) -> None:
        """/control/joint_position: track targets for the named joints."""
        self._check_ready("joint_position")
        idx = np.array([JOINT_INDEX[n] for n in names])
        target = np.asarray(positions, dtype=float)
        self._check_targets(idx, target)
        with self.lock:
            busy = self.active is not None or bool(self.queue)
            if busy:
                rid = self.active.request_id if self.active else self.queue[0].request_id
                raise CommandError(
                    "", f"joint_position refused: motion {rid} is running (StopMove first)", "busy"
                )
            self._inbox.append(("joints", idx, target))

    def stream_frame(self, request_id: int, position: list[float], finished: bool) -> None:
        """/control/streaming_command: one frame of the open stream."""
        with self.lock:
            s = self.active
        if not isinstance(s, Stream) or s.closed:
            raise CommandError(
                "request_id", f"no stream is open (got request_id {request_id})", "no_stream"
            )
        if request_id != s.request_id:
            raise CommandError(
                "request_id", f"the open stream is {s.request_id}, got {request_id}", "bad_value"
            )
        if finished and not position:
            self._inbox.append(("frame", s, None, True))
            return
        n = s.expected_length()
        if len(position) != n:
            raise CommandError(
                "position",
                f"the {s.kind} stream on {s.group} takes {n} values, got {len(position)}",
                "bad_length",
            )
        x = np.asarray(position, dtype=float)
        if s.ee:
            targets = {}
            sides = {"Primary": ("left",), "Secondary": ("right",), "BothArms": ("left", "right")}[
                s.group
            ]
            for k, side in enumerate(sides):
                qv = x[7 * k + 3 : 7 * k + 7]
                norm = float(np.linalg.norm(qv))
                if abs(norm - 1.0) > 1e-3:
                    raise CommandError(
                        f"position[{7 * k + 3}:{7 * k + 7}]",
                        f"quaternion must have unit norm (within 0.001), got norm {norm:.6g}",
                        "not_unit_quaternion",
                    )
                targets[side] = pose_to_se3(x[7 * k : 7 * k + 7])
            self._inbox.append(("frame", s, targets, finished))
        else:
            self._check_targets(s.idx, x)
            self._inbox.append(("frame", s, x, finished))

    def reserve(self, motion: bool = True) -> Ticket:
        """Take the next request id when a goal is accepted: motions are queued in this
        order, and a StopMove (or a fault) drops every motion reserved before it, even
        one still being planned."""
        with self.lock:
            seq = self._seq_next if motion else -1
            if motion:
                self._seq_next += 1
            return Ticket(next(self.ids), seq, self._epoch)

    def _drop_reserved(self, why: str) -> None:
        with self.lock:
            self._epoch += 1
            self._epoch_reason = why

    def submit(self, goal: Any, ticket: Ticket | None = None) -> Motion:
        """A MoveRobot goal: returns its motion (queued), or one already finished when it
        was refused (then nothing moves). StopMove acts at once."""
        t, g = goal.type, goal.motion_group
        if t == "StopMove":
            rid = ticket.request_id if ticket is not None else self.reserve(False).request_id
            m = Motion(rid, g)
            m.kind = "StopMove"
            self._drop_reserved("dropped by StopMove")
            with self.lock:
                self.latest_queued = rid
            self._inbox.append(("stop", m))
            return m
        if ticket is None or ticket.seq < 0:
            ticket = self.reserve()
        with self._plan_turn:  # plan and queue in the order the goals were accepted
            self._plan_turn.wait_for(lambda: self._seq_done == ticket.seq)
        try:
            return self._plan_and_queue(goal, ticket)
        finally:
            with self._plan_turn:
                self._seq_done += 1
                self._plan_turn.notify_all()

    def _plan_and_queue(self, goal: Any, ticket: Ticket) -> Motion:
        rid, t, g = ticket.request_id, goal.type, goal.motion_group

        def refuse(m: Motion, why: str) -> Motion:
            m.finish(False, why)
            with self.lock:
                self.latest_errordrop = rid
            return m

        if ticket.epoch != self._epoch:
            return refuse(Motion(rid, g), self._epoch_reason)
        try:
            self._check_ready(t)
        except CommandError as e:
            return refuse(Motion(rid, g), str(e))
        motion: Motion
        if t == "MoveJoint":
            motion = JointMove(rid, g, goal.target)
        elif t == "MoveLine":
            motion = (
                TorsoLine(rid, goal.target, self.speed_ratio)
                if g == "Torso"
                else LineMove(rid, g, goal.target, self.speed_ratio)
            )
        else:
            motion = Stream(rid, g, t == "StartEEPoseStreaming", self.stream_watchdog)
        with self.lock:
            prev = self.queue[-1] if self.queue else self.active
            start = (
                prev.final_q if prev is not None and prev.final_q is not None else self.ref.q.copy()
            )
        try:
            motion.plan(start, self.limits, self._planning_kin())
        except MotionError as e:
            return refuse(motion, str(e))
        with self.lock:
            if ticket.epoch != self._epoch:  # a stop or a fault came while we planned
                motion.finish(False, self._epoch_reason)
                self.latest_errordrop = rid
                return motion
            self.queue.append(motion)
            self.latest_queued = rid
            # a new motion ends an open stream (ruling 7)
            if isinstance(self.active, Stream) and not self.active.closed:
                self._inbox.append(("close_stream", self.active, "a new motion was queued"))
        return motion

    def cancel(self, motion: Motion) -> None:
        """Cancel a goal: drop it if queued, stop it within the limits if running."""
        with self.lock:
            if motion in self.queue:
                self.queue.remove(motion)
                motion.finish(False, "canceled before it started")
                self.latest_errordrop = motion.request_id
                return
        self._inbox.append(("cancel", motion))

    def set_property(self, prop: str, value: Any) -> tuple[int, bool, str]:
        """Apply a checked SetProperty; returns (request_id, success, message)."""
        rid = self.next_id()
        try:
            msg = self._apply_property(prop, value)
        except CommandError as e:
            with self.lock:
                self.latest_errordrop = rid
            return rid, False, str(e)
        with self.lock:
            self.latest_finished = rid
        return rid, True, msg

    def _apply_property(self, prop: str, value: Any) -> str:
        if prop == "SpeedRatio":
            self.speed_ratio = float(value)
            self._inbox.append(("limits",))
            return f"speed ratio {value:g}"
        if prop == "SafeLevel":
            self.safe_level = float(value)
            self._inbox.append(("limits",))
            return f"safety level {value:g}"
        if prop in ("TcpPrimary", "TcpSecondary"):
            side = "left" if prop == "TcpPrimary" else "right"
            with self.lock:
                if self.active is not None or self.queue:
                    raise CommandError("value", f"{prop} cannot change while a motion runs", "busy")
            self._inbox.append(("tcp", side, tuple(value)))
            return f"{side} tool frame set"
        if prop == "ClearError":
            self._inbox.append(("clear",))
            return "errors cleared" if self.status == "Error" else "no error to clear"
        if prop == "EnableDrag":
            if value and self.status == "Error":
                raise CommandError("value", "drag refused: the robot is in Error", "robot_error")
            self._inbox.append(("mode", "drag" if value else "position"))
            return "drag on" if value else "drag off, holding the pose"
        if prop == "EnableSleep":
            self._inbox.append(("mode", "sleep" if value else "position"))
            return "asleep: motors disabled" if value else "awake, holding the pose"
        if prop == "SwitchRunMode":
            mode = ("position", "joint_impedance", "drag", "cart_impedance")[int(value)]
            if mode == "drag" and self.status == "Error":
                raise CommandError("value", "drag refused: the robot is in Error", "robot_error")
            self._inbox.append(("mode", mode))
            return f"run mode {mode.replace('_', ' ')}"
        if prop in ("JointStiffness", "JointDamping"):
            arr = np.full(14, value[0]) if len(value) == 1 else np.asarray(value, float)
            self._inbox.append(("gains", prop, arr))
            return f"{prop} set"
        if prop == "CartStiffness":
            self._inbox.append(("cart", float(value), None))
            return "Cartesian stiffness set"
        if prop == "CartDampingRatio":
            self._inbox.append(("cart", None, float(value)))
            return "Cartesian damping ratio set"
        raise CommandError("property_type", f"unknown property {prop!r}", "bad_enum")

    def _planning_kin(self) -> Kinematics:
        """The kinematics for the calling thread: Pinocchio's data is per thread, the
        model (tool frames included) is shared."""
        local: Kinematics | None = getattr(self._tls, "kin", None)
        if local is None:
            local = self._tls.kin = self.kin.clone()
        return local

    # --- the loop (one thread) -----------------------------------------------------------

    def _process_inbox(self, t: float) -> None:
        while self._inbox:
            item: Any = self._inbox.popleft()
            kind = item[0]
            if kind == "joints":
                _, idx, target = item
                if self.active is None and self.status != "Error" and self.mode != "sleep":
                    self._track_to(idx, target)
            elif kind == "frame":
                # item: ("frame", stream, targets or None, finished)
                s = self.active
                data, finished = item[2], item[3]
                if not isinstance(s, Stream) or s is not item[1] or s.closed:
                    continue
                s.last_frame = t
                s.frames += 1
                if self.frame_applied is not None:  # a benchmark's probe
                    self.frame_applied.append(time.perf_counter())
                if data is not None:
                    if s.ee:
                        q = (self.ref.q if s.prev_q is None else s.prev_q).copy()
                        for side, T in data.items():
                            for _ in range(5):
                                self.kin.ik_step(q, side, T)
                        s.prev_q = q
                        self._stream_target(s, t, q[s.idx], finished)
                    else:
                        self._stream_target(s, t, data, finished)
                if finished:
                    self._close_stream(s, "streaming_finished")
            elif kind == "close_stream":
                s = self.active
                if isinstance(s, Stream) and s is item[1] and not s.closed:
                    self._close_stream(s, item[2])
            elif kind == "stop":
                self._stop_all(item[1], "dropped by StopMove")
            elif kind == "cancel":
                if self.active is not None and item[1] is self.active:
                    self.latest_errordrop = self.active.request_id
                    self._stop_active("canceled")
            elif kind == "limits":
                self._set_limits()
            elif kind == "tcp":
                self.kin.set_tcp(item[1], item[2])
            elif kind == "clear":
                if self.status == "Error":
                    self.status = "Idle"
                    self.error = ""
                    self.error_code = [0] * N
                    self.observer.reset()
            elif kind == "mode":
                self._switch_mode(item[1], t)
            elif kind == "gains":
                if item[1] == "JointStiffness":
                    self.stiffness = item[2]
                else:
                    self.damping = item[2]
            elif kind == "cart":
                if item[1] is not None:
                    self.cart_stiffness = item[1]
                if item[2] is not None:
                    self.cart_damping_ratio = item[2]

    def _switch_mode(self, mode: str, t: float) -> None:
        if mode == self.mode:
            return
        if mode in ("drag", "sleep"):
            self._drop_reserved(f"dropped: switching to {mode}")
            self._stop_all(None, f"dropped: switching to {mode}")
        self.mode = mode
        # whatever the mode, the reference restarts from where the robot is
        self.ref.q[:] = self._q
        self.ref.qd[:] = 0.0
        self.ref.qdd[:] = 0.0
        self._reset_tracker(stop=False)
        self.observer.reset()
        self._cart_ref.clear()

    def _close_stream(self, s: Stream, why: str) -> None:
        s.closed = why
        s.state = "closed"
        if s.prev_target is not None:  # come to rest at the last frame
            self._track_to(s.idx, s.prev_target)
        with self.lock:
            self.latest_finished = s.request_id
            self.active = None

    def _stop_active(self, why: str) -> None:
        m = self.active
        if m is None:
            return
        if isinstance(m, Stream):
            self._close_stream(m, why)
        else:
            m.finish(False, why)
            with self.lock:
                self.active = None
        self._reset_tracker(stop=True)

    def _stop_all(self, stop: Motion | None, why: str) -> None:
        with self.lock:
            dropped = list(self.queue)
            self.queue.clear()
        for m in dropped:
            m.finish(False, why)
            self.latest_errordrop = m.request_id
        if self.active is not None:
            self.latest_errordrop = self.active.request_id
            self._stop_active("stopped by StopMove" if stop is not None else why)
        elif stop is not None:
            self._reset_tracker(stop=True)
        if stop is not None:
            self._stopper = stop

    def _fault(self, why: str, joint: int, code: int) -> None:
        self._drop_reserved(f"dropped: fault: {why}")
        self.status = "Error"
        self.error = why
        self.error_code = [0] * N
        self.error_code[joint] = code
        if self.active is not None:
            self.latest_errordrop = self.active.request_id
            m = self.active
            if isinstance(m, Stream):
                self._close_stream(m, f"fault: {why}")
            else:
                m.finish(False, f"fault: {why}")
                self.active = None
        with self.lock:
            dropped = list(self.queue)
            self.queue.clear()
        for m in dropped:
            m.finish(False, f"dropped: fault: {why}")
        # hold where the robot is now, at rest
        self.ref.q[:] = self._q
        self.ref.qd[:] = 0.0
        self.ref.qdd[:] = 0.0
        self._reset_tracker(stop=False)

    def update(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, bool]:
        """One cycle: returns the joint torques and whether the motors are enabled."""
        self._q = q
        if self._start_t is None:
            self._start_t = t
            self.ref.q[:] = q
            self._reset_tracker(stop=False)
        self._t = t
        self._process_inbox(t)
        if self.status == "Init" and t - self._start_t >= INIT_S:
            self.status = "Idle"
        kin, ref, dt = self.kin, self.ref, self.dt

        if self.mode == "sleep":
            ref.q[:] = q
            ref.qd[:] = 0.0
            self._tau[:] = 0.0
            self._inp.current_position = q.tolist()
            self._finish_cycle()
            return self._tau, False

        # --- motion generation
        # a queued motion starts from rest: while the tracker still moves joints (a
        # joint_position target, the end of a stream), it waits for them to arrive
        if self.active is None and self.status != "Error" and not self._tracking:
            with self.lock:
                nxt = self.queue.popleft() if self.queue else None
            if nxt is not None:
                if nxt.start_q is not None and np.max(np.abs(nxt.start_q - ref.q)) > 1e-3:
                    try:  # the state moved since planning (a stream, a stop): plan again
                        nxt.plan(ref.q.copy(), self.limits, kin)
                    except MotionError as e:
                        nxt.finish(False, str(e))
                        self.latest_errordrop = nxt.request_id
                        nxt = None
                if nxt is not None:
                    self.active = nxt
                    self._tracking = False
                    nxt.start(t, ref, self.limits, kin)
        m = self.active
        if m is not None and not isinstance(m, Stream):
            if m.step(t + dt, dt, ref, kin):
                m.finish(True, "done")
                with self.lock:
                    self.active = None
                    self.latest_finished = m.request_id
                self._reset_tracker(stop=False)
        else:
            if isinstance(m, Stream) and t - m.last_frame > m.watchdog:
                self._close_stream(m, f"watchdog: no frame for {m.watchdog:g} s")
            if self._tracking:
                res = self._otg.update(self._inp, self._out)
                self._out.pass_to_input(self._inp)
                ref.q[:] = self._out.new_position
                ref.qd[:] = self._out.new_velocity
                ref.qdd[:] = self._out.new_acceleration
                if res == Result.Finished:
                    if self._inp.control_interface == ControlInterface.Velocity:
                        self._reset_tracker(stop=False)
                        self._stopped()
                    elif any(self._inp.target_velocity):
                        # reached a moving target and no newer frame: stop there
                        self._track_to(np.arange(N), np.asarray(self._inp.target_position))
                    else:
                        self._tracking = False
            else:
                ref.qd[:] = 0.0
                ref.qdd[:] = 0.0
                self._stopped()

        # --- control law
        M = kin.mass(q)
        h = kin.nle(q, qd)
        g = kin.gravity(q)
        tau = self._tau
        err = ref.q - q
        acc = self._acc
        np.add(ref.qdd, self._kp * err + self._kd * (ref.qd - qd), out=acc)
        if self.mode != "position":
            # compliant arms are not servoed: their position error must not reach the
            # torso and neck through the coupling terms of M
            acc[ARM_JOINTS] = 0.0
        tau[:] = M @ acc + h
        if self.mode == "joint_impedance":
            a = ARM_JOINTS
            tau[a] = self.stiffness * err[a] - self.damping * qd[a] + g[a]
        elif self.mode == "drag":
            a = ARM_JOINTS
            tau[a] = g[a] - DRAG_DAMPING * qd[a]
        elif self.mode == "cart_impedance":
            self._cartesian(q, qd, g, M)
        lim = self.limits.effort
        np.minimum(np.maximum(tau, -lim, out=tau), lim, out=tau)

        # --- safety (position control only: in the compliant modes pushing is the point)
        if self.status not in ("Error", "Init"):
            self._safety(q, qd, tau, M, g)
        self._finish_cycle()
        return tau, True

    def _stopped(self) -> None:
        st = self._stopper
        if st is not None:
            st.finish(True, "stopped")
            self.latest_finished = st.request_id
            self._stopper = None

    def _cartesian(self, q: np.ndarray, qd: np.ndarray, g: np.ndarray, M: np.ndarray) -> None:
        kin, tau = self.kin, self._tau
        K = self.cart_stiffness
        Kx = np.array([K, K, K, K / 10, K / 10, K / 10])
        Dx = 2.0 * self.cart_damping_ratio * np.sqrt(Kx * 2.0)  # ~2 kg apparent mass
        kin.forward(self.ref.q)
        targets = {s: kin.tool_se3(s).copy() for s in ARMS}
        kin.forward(q)
        for side in ARMS:
            idx = ARM_IDX[side]
            J = kin.jacobian(q, side)[:, idx]
            e = pose_error(kin.tool_se3(side), targets[side])
            xd = J @ qd[idx]
            F = Kx * e - Dx * xd
            Jp = np.linalg.pinv(J, rcond=1e-3)
            null = (np.eye(7) - J.T @ Jp.T) @ (5.0 * (kin.home[idx] - q[idx]) - 0.5 * qd[idx])
            tau[idx] = J.T @ F + g[idx] + null

    def _safety(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, M: np.ndarray, g: np.ndarray
    ) -> None:
        scale = 1.5 - self.safe_level  # stricter level, lower thresholds
        r = self.observer.update(M, self.kin.coriolis_t_v(q, qd), g, qd, tau, self.dt)
        if self.mode != "position":
            return
        over = np.abs(r) - COLLISION_NM * scale
        j = int(np.argmax(over))
        if over[j] > 0:
            self._fault(f"collision: {abs(r[j]):.1f} Nm external torque on {JOINT_NAMES[j]}", j, 20)
            return
        err = np.abs(self.ref.q - q)
        j = int(np.argmax(err))
        if err[j] > TRACKING_RAD * scale:
            self._fault(f"position error {err[j]:.3f} rad on {JOINT_NAMES[j]}", j, 20)
            return
        verr = np.abs(self.ref.qd - qd)
        j = int(np.argmax(verr))
        if verr[j] > VELOCITY_RAD_S * scale:
            self._fault(f"velocity error {verr[j]:.3f} rad/s on {JOINT_NAMES[j]}", j, 10)

    def _finish_cycle(self) -> None:
        self._thermal_k += 1
        if self._thermal_k == THERMAL_EVERY:  # temperatures change slowly: 100 Hz will do
            self._thermal_k = 0
            self.thermal.update(self._tau, THERMAL_EVERY * self.dt)
        if self.status != "Error" and self.status != "Init":
            busy = self.active is not None or self._tracking or bool(self.queue)
            self.status = "Running" if busy else "Idle"

    def take_snapshot(self, t: float, q: np.ndarray, qd: np.ndarray, wrench: np.ndarray) -> State:
        """Copy the state for publication (call from the loop thread)."""
        s = State(
            time=t,
            q=q.copy(),
            qd=qd.copy(),
            tau=self._tau.copy(),
            status=self.status,
            run_mode={
                "position": "Position",
                "joint_impedance": "Impedance",
                "cart_impedance": "Impedance",
                "drag": "Drag",
                "sleep": "Sleep",
            }[self.mode],
            latest_queued_id=self.latest_queued,
            latest_finished_id=self.latest_finished,
            latest_errordrop_id=self.latest_errordrop,
            motor_status=["OP"] * N,
            temperature=self.thermal.T.copy(),
            error_code=list(self.error_code),
            wrench=wrench.copy(),
            error=self.error,
        )
        s.ee_pose = self.kin.ee_pose(q)
        s.torso_pose = self.kin.torso_pose(q)
        return s
