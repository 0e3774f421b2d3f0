"""The controller: the 1 kHz cycle from joint state to joint torques.

Each cycle (:meth:`Controller.update`): apply the commands that arrived since the last
cycle (:mod:`.commands`, dispatched by type in :mod:`.inbox`), start the next queued
motion (:mod:`.goals`), let the active motion (or the online tracker, :mod:`.tracker`) write
the joint reference, turn reference and state into torques for the run mode
(:mod:`.laws`), clamp them to the effort limits scaled by the safety level, and check
safety (:mod:`.safety`). A fault stops the robot where it is, drops the queue, holds
the pose and puts the state in Error until ClearError.

Requests come from other threads (Zenoh, action goals) through :meth:`submit`,
:meth:`set_property` (:mod:`.properties`) and the ``command_*`` methods; they are
checked there and posted to the loop, which never waits on them.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Any, Final

import numpy as np
from ruckig import Result

from schemas import JOINT_NAMES, CommandError

from . import commands as cmd
from . import inbox, requests
from .goals import Goals, Ticket
from .kinematics import Kinematics
from .laws import Laws
from .limits import Limits
from .modes import RunMode, Status
from .motions import Motion, MotionError, Reference, Stream
from .motors import OFFLINE_CODE, Motors
from .properties import apply_property
from .safety import Fault, Safety
from .state import State, snapshot
from .thermal import ThermalModel
from .tracker import Tracker

N: Final = len(JOINT_NAMES)  # the document's joints, in its order
INIT_S: Final = 0.05  # motors reach OP this long after start
THERMAL_EVERY: Final = 10  # cycles between thermal model updates

__all__ = ["Controller", "State", "Ticket"]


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
        self.mode = RunMode.POSITION
        #: the mode once every posted switch is applied, and where leaving drag or sleep
        #: goes back to (both kept by the SetProperty handlers, under ``mode_lock``)
        self.requested_mode = RunMode.POSITION
        self.resume_mode = {RunMode.DRAG: RunMode.POSITION, RunMode.SLEEP: RunMode.POSITION}
        self.mode_lock = threading.Lock()
        self.goals = Goals()
        self.laws = Laws(kin, N)
        self.safety = Safety(kin, N, friction, dt)
        self.thermal = ThermalModel(N)
        self.motors = Motors(N)
        self.tracker = Tracker(N, dt, self.ref)
        self.error = ""
        self.error_code = [0] * N
        self.status = Status.INIT
        self._start_t: float | None = None
        self._inbox: deque[cmd.Command] = deque()
        self.torques = np.zeros(N)
        self._thermal_k = 0
        self._stopper: Motion | None = None
        #: called in the loop's thread on each fault, once the arms hold (the core stops
        #: the rest of the robot and reports it)
        self.on_fault: Callable[[Fault], None] | None = None
        #: When a list: the wall time (perf_counter) at which each stream frame reached
        #: the loop, the cycle whose torques first use it (for bench/control.py).
        self.frame_applied: list[float] | None = None
        self._tls = threading.local()
        self._q = q0.copy()
        self._reset_tracker(stop=False)

    @property
    def active(self) -> Motion | None:
        """The running motion (or open stream), if any."""
        return self.goals.active

    def post(self, command: cmd.Command) -> None:
        """Hand a checked command to the loop (any thread)."""
        self._inbox.append(command)

    def next_id(self) -> int:
        return self.goals.next_id()

    def reserve(self, motion: bool = True) -> Ticket:
        """Take the next request id when a goal is accepted (see :mod:`.goals`)."""
        return self.goals.reserve(motion)

    def _set_limits(self) -> None:
        self.limits = self.base_limits.scaled(self.speed_ratio, self.safe_level)
        self.tracker.set_limits(self.limits)

    def _reset_tracker(self, stop: bool) -> None:
        self.limits = self.base_limits.scaled(self.speed_ratio, self.safe_level)
        self.tracker.reset(self.limits, stop)

    # --- requests (any thread) ----------------------------------------------------------

    def command_joints(self, names: list[str], positions: list[float]) -> None:
        """/control/joint_position: track targets for the named joints."""
        self.post(requests.joint_command(self, names, positions))

    def stream_frame(self, request_id: int, position: list[float], finished: bool) -> None:
        """/control/streaming_command: one frame of the open stream."""
        self.post(requests.stream_command(self, request_id, position, finished))

    def submit(self, goal: Any, ticket: Ticket | None = None) -> Motion:
        """A MoveRobot goal: returns its motion (queued), or one already finished when it
        was refused (then nothing moves). StopMove acts at once."""
        goals = self.goals
        if goal.type == "StopMove":
            rid = ticket.request_id if ticket is not None else goals.reserve(False).request_id
            m = Motion(rid, goal.motion_group or "WholeBody")  # the whole robot (ruling 24)
            m.kind = "StopMove"
            goals.drop_reserved("dropped by StopMove")
            with goals.lock:
                goals.latest_queued = rid
            self.post(cmd.StopMove(m))
            return m
        if ticket is None or ticket.seq < 0:
            ticket = goals.reserve()
        with goals.turn(ticket):
            return requests.plan_and_queue(self, goal, ticket)

    def cancel(self, motion: Motion) -> None:
        """Cancel a goal: drop it if queued, stop it within the limits if running."""
        if self.goals.remove_queued(motion):
            motion.finish(False, "canceled before it started")
            self.goals.latest_errordrop = motion.request_id
            return
        self.post(cmd.Cancel(motion))

    def set_property(self, prop: str, value: Any) -> tuple[int, bool, str]:
        """Apply a SetProperty whose value ``parse_property`` checked; returns
        (request_id, success, message). A refusal takes no id (request_id 0, ruling 25),
        so that a ROS client, whose SetProperty has only ``request_id``, tells it from
        success; an accepted request takes the shared counter's next (ruling 6)."""
        try:
            msg = apply_property(self, prop, value)
        except CommandError as e:
            return 0, False, str(e)
        # the state's latest_* ids describe motions only (ruling 23)
        return self.next_id(), True, msg

    def planning_kin(self) -> Kinematics:
        """The kinematics for the calling thread: Pinocchio's data is per thread, the
        model (tool frames included) is shared."""
        local: Kinematics | None = getattr(self._tls, "kin", None)
        if local is None:
            local = self._tls.kin = self.kin.clone()
        return local

    # --- the loop (one thread) ----------------------------------------------------------

    def _process_inbox(self, t: float) -> None:
        while self._inbox:
            inbox.apply(self, self._inbox.popleft(), t)

    def _hold_here(self) -> None:
        """The reference restarts from where the robot is, at rest."""
        self.ref.q[:] = self._q
        self.ref.qd[:] = 0.0
        self.ref.qdd[:] = 0.0
        self._reset_tracker(stop=False)

    def _switch_mode(self, mode: RunMode) -> None:
        if mode == self.mode:
            return
        if mode in (RunMode.DRAG, RunMode.SLEEP):
            self.goals.drop_reserved(f"dropped: switching to {mode.value}")
            self._stop_all(None, f"dropped: switching to {mode.value}")
        self.mode = mode
        self._hold_here()  # whatever the mode, the reference restarts from the robot
        self.safety.reset()

    def _close_stream(self, s: Stream, why: str, hold_here: bool = False) -> None:
        """End the stream. A finished stream comes to rest at its last frame; one whose
        client went silent (``hold_here``, the watchdog) decelerates within the limits
        from where it is (ruling 7): the last frame may be far ahead, and nobody is
        there any more to want it reached."""
        s.closed = why
        s.state = "closed"
        if hold_here:
            self._reset_tracker(stop=True)
        elif s.prev_target is not None:  # come to rest at the last frame
            self.tracker.track_to(s.idx, s.prev_target)
        with self.goals.lock:
            self.goals.latest_finished = s.request_id
            self.goals.active = None

    def _stop_active(self, why: str) -> None:
        m = self.goals.active
        if m is None:
            return
        if isinstance(m, Stream):
            self._close_stream(m, why)
        else:
            m.finish(False, why)
            with self.goals.lock:
                self.goals.active = None
        self._reset_tracker(stop=True)

    def _stop_all(self, stop: Motion | None, why: str) -> None:
        goals = self.goals
        dropped = goals.take_queue()
        if goals.active is not None:
            goals.latest_errordrop = goals.active.request_id
            self._stop_active("stopped by StopMove" if stop is not None else why)
        elif stop is not None:
            self._reset_tracker(stop=True)
        for m in dropped:  # latest_errordrop ends on the last motion dropped (ruling 23)
            m.finish(False, why)
            goals.latest_errordrop = m.request_id
        if stop is not None:
            self._stopper = stop

    def motor_dropout(self, joint: int, seconds: float) -> None:
        """Make motor ``joint`` (index) drop out of OP for ``seconds`` (any thread)."""
        if not 0 <= joint < N:
            raise ValueError(f"joint index must be in [0, {N}), got {joint}")
        self.post(cmd.MotorDropout(joint, seconds))

    def _dropout(self, joint: int, seconds: float, t: float) -> None:
        self.motors.drop(joint, t, seconds)
        why = f"motor drop-out: {JOINT_NAMES[joint]} left EtherCAT OP (code {OFFLINE_CODE})"
        self._drop_motions(why)
        if self.status != Status.ERROR:
            self.status = Status.INIT
        self.error_code[joint] = OFFLINE_CODE
        if self.on_fault is not None:
            self.on_fault(Fault(why, joint, OFFLINE_CODE))

    def _drop_motions(self, why: str) -> None:
        """End the active motion and the queue for ``why``; hold where the robot is."""
        goals = self.goals
        goals.drop_reserved(f"dropped: {why}")
        m = goals.active
        if m is not None:
            goals.latest_errordrop = m.request_id
            if isinstance(m, Stream):
                self._close_stream(m, why)
            else:
                m.finish(False, why)
                goals.active = None
        for m in goals.take_queue():
            m.finish(False, f"dropped: {why}")
            goals.latest_errordrop = m.request_id
        self._hold_here()

    def _fault(self, fault: Fault) -> None:
        self.status = Status.ERROR
        self.error = fault.why
        self.error_code = [0] * N
        self.error_code[fault.joint] = fault.code
        self._drop_motions(f"fault: {fault.why}")
        if self.on_fault is not None:
            self.on_fault(fault)

    def update(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, bool]:
        """One cycle: returns the joint torques and whether the motors are enabled."""
        self._q = q
        if self._start_t is None:
            self._start_t = t
            self.ref.q[:] = q
            self._reset_tracker(stop=False)
        self._process_inbox(t)
        if self.motors.update(t):  # the last motor is back in OP
            self.error_code = [0 if c == OFFLINE_CODE else c for c in self.error_code]
            self._hold_here()
            self.safety.reset()
        if self.status == Status.INIT and t - self._start_t >= INIT_S and not self.motors.dropped:
            self.status = Status.IDLE
        kin, ref = self.kin, self.ref

        if self.mode == RunMode.SLEEP or self.motors.dropped:  # brakes hold the joints
            ref.q[:] = q
            ref.qd[:] = 0.0
            self.torques[:] = 0.0
            self.tracker.follow(q)
            self._finish_cycle()
            return self.torques, False

        self._generate(t)
        M = kin.mass(q)
        h = kin.nle(q, qd)
        g = kin.gravity(q)
        tau = self.torques
        self.laws.torques(self.mode, tau, q, qd, ref.q, ref.qd, ref.qdd, M, h, g)
        lim = self.limits.effort
        np.minimum(np.maximum(tau, -lim, out=tau), lim, out=tau)
        if self.status != Status.ERROR and self.status != Status.INIT:
            g_base = kin.base_gravity(q)  # the observer: the base's acceleration as gravity
            fault = self.safety.check(
                self.mode, self.safe_level, q, qd, ref.q, ref.qd, tau, M, g_base
            )
            if fault is not None:
                self._fault(fault)
        self._finish_cycle()
        return tau, True

    def _generate(self, t: float) -> None:
        """Motion generation: the active motion, or the tracker, writes the reference."""
        goals, ref, kin, dt, tracker = self.goals, self.ref, self.kin, self.dt, self.tracker
        # a queued motion starts from rest: while the tracker still moves joints (a
        # joint_position target, the end of a stream), it waits for them to arrive
        if goals.active is None and self.status != Status.ERROR and not tracker.tracking:
            nxt = goals.pop_next()
            if nxt is not None:
                if nxt.start_q is not None and np.max(np.abs(nxt.start_q - ref.q)) > 1e-3:
                    try:  # the state moved since planning (a stream, a stop): plan again
                        nxt.plan(ref.q.copy(), self.limits, kin)
                    except MotionError as e:
                        nxt.finish(False, str(e))
                        goals.latest_errordrop = nxt.request_id
                        nxt = None
                if nxt is not None:
                    goals.active = nxt
                    tracker.tracking = False
                    nxt.start(t, ref, self.limits, kin)
        m = goals.active
        if m is not None and not isinstance(m, Stream):
            if m.step(t + dt, dt, ref, kin):
                m.finish(True, "done")
                with goals.lock:
                    goals.active = None
                    goals.latest_finished = m.request_id
                self._reset_tracker(stop=False)
            return
        if isinstance(m, Stream) and t - m.last_frame > m.watchdog:
            self._close_stream(m, f"watchdog: no frame for {m.watchdog:g} s", hold_here=True)
        if tracker.tracking:
            if tracker.step() == Result.Finished:
                if tracker.stopping:
                    self._reset_tracker(stop=False)
                    self._stopped()
                elif tracker.moving_target:
                    tracker.hold_current()  # reached a moving target, no newer frame
                else:
                    tracker.tracking = False
        else:
            ref.qd[:] = 0.0
            ref.qdd[:] = 0.0
            self._stopped()

    def _stopped(self) -> None:
        st = self._stopper
        if st is not None:
            st.finish(True, "stopped")
            self.goals.latest_finished = st.request_id
            self._stopper = None

    def _finish_cycle(self) -> None:
        self._thermal_k += 1
        if self._thermal_k == THERMAL_EVERY:  # temperatures change slowly: 100 Hz will do
            self._thermal_k = 0
            self.thermal.update(self.torques, THERMAL_EVERY * self.dt)
        if self.status != Status.ERROR and self.status != Status.INIT:
            goals = self.goals
            busy = goals.active is not None or self.tracker.tracking or bool(goals.queue)
            self.status = Status.RUNNING if busy else Status.IDLE

    def close(self) -> None:
        """Free what the loop allocated once (the tracker's Ruckig objects); call after
        the loop has stopped."""
        self.tracker.close()

    def take_snapshot(self, t: float, q: np.ndarray, qd: np.ndarray, wrench: np.ndarray) -> State:
        """Copy the state for publication (call from the loop thread)."""
        return snapshot(self, t, q, qd, wrench)
