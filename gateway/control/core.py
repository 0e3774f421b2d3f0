"""The controller core as a backend: sections 1-2 of the interface for any robot.

:class:`RobotCore` serves the joint feedback, the server state, joint_position,
set_property, move_robot and the streams over a :class:`~gateway.control.plant.Plant`,
and runs the loop on its own thread: read the joints, run one controller cycle, write
the torques, step the plant; it publishes the joint feedback (default 200 Hz), the
server state (default 50 Hz) and, on a simulated clock, the clock (100 Hz), all stamped
with the plant's time, and paces itself to ``speed`` times real time (``speed=0``: as
fast as it can, or as the plant's own ``step`` allows, as on hardware).

The goal tickets, request ids, queue, properties and streams live here and in the
:class:`~gateway.control.controller.Controller`, once: a backend brings the plant, and
hooks what else it drives (base, tools, sensors, world) into the loop by overriding
:meth:`RobotCore.before_step` and :meth:`RobotCore.after_step`.

>>> with Gateway(RobotCore(plant, kin, limits, home)) as gw:     # doctest: +SKIP
...     gw.wait()
"""

from __future__ import annotations

import gc
import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Final, Literal

import msgspec
import numpy as np

from schemas import (
    JOINT_NAMES,
    Header,
    JointState,
    MoveRobot_Feedback,
    MoveRobot_Result,
    RobotServerState,
    SetProperty_Response,
    Time,
)

from ..provider import Backend, GoalHandle, Hub
from . import commands as cmd
from .controller import Controller, State
from .inertial import InertialGravity
from .kinematics import Kinematics
from .limits import Limits
from .modes import Status
from .motors import OFFLINE_CODE
from .plant import Plant
from .safety import Fault

log = logging.getLogger("robot_gateway.core")

JOINT_FB: Final = "/feedback/joint"
STATE_FB: Final = "/feedback/robot_server_state"
MOVE_ROBOT: Final = "/control/move_robot"
#: The endpoints the core serves for any plant (sections 1 and 2).
PROVIDES: Final = frozenset(
    {
        JOINT_FB,
        STATE_FB,
        "/control/joint_position",
        "/control/set_property",
        MOVE_ROBOT,
        "/control/streaming_command",
    }
)
CLOCK_PERIOD: Final = 0.01  # s between /clock messages on a simulated clock


class RobotCore(Backend):
    """Sections 1-2 over ``plant``: the controller, its loop and their endpoints.

    ``kin`` is the controller's model of the plant, ``limits`` the joint limits,
    ``home`` where the posture terms pull; ``joint_rate`` and ``state_rate`` (Hz) the
    feedback rates, within [1, 1/dt]; ``stream_watchdog`` (s) ends a stream whose
    frames stop.
    """

    name = "core"
    clock: Literal["sim", "wall"] = "sim"
    provides = PROVIDES

    def __init__(
        self,
        plant: Plant,
        kin: Kinematics,
        limits: Limits,
        home: np.ndarray,
        *,
        speed: float = 1.0,
        joint_rate: float = 200.0,
        state_rate: float = 50.0,
        stream_watchdog: float = 0.2,
    ) -> None:
        if speed < 0:
            raise ValueError(f"speed must be >= 0 (0: as fast as possible), got {speed}")
        for what, rate in (("joint_rate", joint_rate), ("state_rate", state_rate)):
            if not 1.0 <= rate <= 1.0 / plant.dt:
                raise ValueError(f"{what} must be in [1, {1 / plant.dt:g}] Hz, got {rate}")
        self.plant = plant
        self.speed = speed
        self.kin = kin
        self.controller = Controller(kin, limits, plant.friction, plant.dt, home, stream_watchdog)
        self.inertial = InertialGravity(kin)  # the base's acceleration, as gravity
        self._joint_every = max(1, round(1.0 / (joint_rate * plant.dt)))
        self._state_every = max(1, round(1.0 / (state_rate * plant.dt)))
        self._clock_every = max(1, round(CLOCK_PERIOD / plant.dt))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._cycle = 0
        self.cycle_times: list[float] | None = None  # set to [] to record loop costs
        #: set to [] to record the control loop proper: read, controller, write (what
        #: runs on a real robot; the rest of a cycle is the plant's and the periphery's)
        self.control_times: list[float] | None = None
        self.state = State()
        self._state_lock = threading.Lock()
        self._hooks: list[Callable[[Any], None]] = []  # called each cycle (tests, viewer)
        self._tickets: dict[int, tuple[Any, Any]] = {}
        self._tickets_lock = threading.Lock()
        self.controller.on_fault = self._protective_stop

    def rates(self) -> dict[str, float]:
        """The joint feedback's and the server state's rates, in Hz of the plant's clock."""
        dt = self.plant.dt
        return {JOINT_FB: 1.0 / (self._joint_every * dt), STATE_FB: 1.0 / (self._state_every * dt)}

    # --- clock and life -----------------------------------------------------------------

    def now(self) -> Time:
        return Time.from_seconds(self.plant.time)

    def start(self, hub: Hub) -> None:
        super().start(hub)
        # What exists now lives as long as the gateway: keep it out of the cyclic
        # collector, whose full passes over a large heap would stall the 1 kHz loop.
        gc.freeze()
        self._thread = threading.Thread(target=self._loop, name="control-1kHz", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        if self._thread is None or not self._thread.is_alive():
            # Free the Ruckig objects now: alive at interpreter exit, nanobind reports
            # each of them (and their types and functions) as leaked.
            self.controller.close()
        gc.unfreeze()  # and let what we leave behind be collected again

    def on_cycle(self, fn: Callable[[Any], None]) -> None:
        """Run ``fn(plant)`` in the loop before each step (to push the robot, say)."""
        self._hooks.append(fn)

    # --- the loop -----------------------------------------------------------------------

    def before_step(self, k: int, t: float) -> None:
        """Drive what else the backend has, after the controller wrote cycle ``k``'s
        torques and before the plant steps (runs on the loop thread)."""

    def after_step(self, k: int, t: float) -> None:
        """Publish what else the backend has, once cycle ``k`` is done (loop thread)."""

    def protective_stop(self, fault: Fault) -> None:
        """Stop what else the backend drives (the base, say): the arms, torso and neck
        already hold. Runs on the loop thread; until ClearError the backend refuses the
        commands that would move it again (see :meth:`in_protective_stop`)."""

    def hold(self, why: str) -> None:
        """The whole robot holds (any thread): the queue and the goals accepted but not
        yet planned are dropped, the active motion or stream and any joint_position
        target decelerate to rest within the limits from where the joints are. The
        state topic then shows the stopped motion as ``latest_errordrop_id``. A backend
        that drives more (the base) stops that too, then calls this."""
        self.controller.goals.drop_reserved(f"dropped: {why}")
        self.controller.post(cmd.Hold(why))

    def in_protective_stop(self) -> bool:
        """A fault holds the whole robot until set_property ClearError; a motor drop-out
        until the motor is back in OP, by itself."""
        return self.controller.status == Status.ERROR or self.controller.motors.dropped

    def protective_stop_reason(self) -> str:
        """Why the robot holds and what ends it, for a refusal's message (empty when it
        does not hold)."""
        ctl = self.controller
        if ctl.status == Status.ERROR:
            return f"the robot is in a protective stop ({ctl.error}); set_property ClearError first"
        if ctl.motors.dropped:
            names = ", ".join(JOINT_NAMES[j] for j in ctl.motors.offline())
            return (
                f"the robot is in Init: motor {names} is not in EtherCAT OP (code 30); it "
                "moves again once every motor is back, by itself"
            )
        return ""

    def _protective_stop(self, fault: Fault) -> None:
        self.protective_stop(fault)
        until = (
            "until the motor is back in EtherCAT OP (by itself; no ClearError needed)"
            if fault.code == OFFLINE_CODE
            else "until set_property ClearError"
        )
        self.hub.report(
            STATE_FB,
            "protective_stop",
            f"protective stop: {fault.why} (motor error code {fault.code} on "
            f"{JOINT_NAMES[fault.joint]}); the whole robot holds, the base and the hands "
            f"included, {until}",
        )

    def _loop(self) -> None:
        plant, ctl = self.plant, self.controller
        wall0 = time.perf_counter()
        sim0 = plant.time
        try:
            while not self._stop.is_set():
                c0 = time.perf_counter()
                k0 = self._cycle
                t, q, qd, wrench = plant.read()
                self.inertial.update(plant.base_acceleration())
                tau, enabled = ctl.update(t, q, qd)
                plant.write(tau, enabled)
                if self.control_times is not None:
                    self.control_times.append(time.perf_counter() - c0)
                self.before_step(k0, t)
                for fn in self._hooks:
                    fn(plant)
                plant.step()
                self._cycle += 1
                k = self._cycle
                self.after_step(k, t)
                if k % self._joint_every == 0:
                    self._publish_joints(t, q, qd, plant.applied)
                if k % self._state_every == 0:
                    self._publish_state(ctl.take_snapshot(t, q, qd, wrench))
                if self.clock == "sim" and k % self._clock_every == 0:
                    self.hub.publish_clock(Time.from_seconds(t))
                if self.cycle_times is not None:
                    self.cycle_times.append(time.perf_counter() - c0)
                if self.speed > 0:  # every cycle: a command waits for at most one
                    ahead = (plant.time - sim0) / self.speed - (time.perf_counter() - wall0)
                    if ahead > 0.0002:
                        time.sleep(ahead)
                    elif ahead < -0.5:  # fell behind (a pause): do not race to catch up
                        wall0 = time.perf_counter() - (plant.time - sim0) / self.speed
        except Exception:
            log.exception("the control loop stopped")
            raise

    def _publish_joints(self, t: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        self.hub.publish(
            JOINT_FB,
            JointState(
                header=Header(stamp=Time.from_seconds(t)),
                name=list(JOINT_NAMES),
                position=q.tolist(),
                velocity=qd.tolist(),
                effort=tau.tolist(),
            ),
        )

    def _publish_state(self, s: State) -> None:
        with self._state_lock:
            self.state = s
        self.hub.publish(
            STATE_FB,
            RobotServerState(
                timestamp=round(s.time * 1e9),
                status=s.status,
                run_mode=s.run_mode,
                latest_queued_id=s.latest_queued_id,
                latest_finished_id=s.latest_finished_id,
                latest_errordrop_id=s.latest_errordrop_id,
                motor_status=s.motor_status,
                motor_temperature=s.temperature.tolist(),
                motor_error_code=s.error_code,
                joint_position=s.q.tolist(),
                joint_velocity=s.qd.tolist(),
                joint_torque=s.tau.tolist(),
                force_sensor=s.wrench.tolist(),
                ee_pose=s.ee_pose,
                torso_pose_X_Z_RY=s.torso_pose,
            ),
        )

    # --- the endpoints ------------------------------------------------------------------

    def on_command(self, name: str, msg: Any) -> None:
        if name == "/control/joint_position":
            self.controller.command_joints(msg.name, msg.position)
        elif name == "/control/streaming_command":
            self.controller.stream_frame(msg.request_id, msg.position, msg.streaming_finished)
        else:
            super().on_command(name, msg)

    def call(self, name: str, request: Any) -> msgspec.Struct:
        if name == "/control/set_property":
            rid, ok, message = self.controller.set_property(request.property_type, request.parsed())
            return SetProperty_Response(request_id=rid, success=ok, message=message)
        return super().call(name, request)

    def accept(self, name: str, goal: Any) -> None:
        if name == MOVE_ROBOT:  # take the goal's place in line now
            with self._tickets_lock:
                self._tickets[id(goal)] = (goal, self.controller.reserve(goal.type != "StopMove"))

    def execute(self, name: str, goal: GoalHandle) -> msgspec.Struct | None:
        if name != MOVE_ROBOT:
            return super().execute(name, goal)
        ctl = self.controller
        with self._tickets_lock:
            _, ticket = self._tickets.pop(id(goal.goal), (None, None))
        m = ctl.submit(goal.goal, ticket)
        canceled = False
        while not m.done.wait(0.05):
            if self._stop.is_set():  # the loop that would end the motion is gone
                return goal.abort(
                    MoveRobot_Result(
                        success=False,
                        request_id=m.request_id,
                        message="the gateway stopped while the motion ran",
                    )
                )
            if goal.cancel_requested and not canceled:
                ctl.cancel(m)
                canceled = True
            goal.publish_feedback(
                MoveRobot_Feedback(request_id=m.request_id, progress=m.progress, state=m.state)
            )
        result = MoveRobot_Result(success=m.success, request_id=m.request_id, message=m.message)
        was_canceled = canceled or (goal.cancel_requested and not m.success)
        # A canceled motion's last feedback says so, not "failed" (issue 14).
        state = "canceled" if was_canceled else m.state
        goal.publish_feedback(
            MoveRobot_Feedback(request_id=m.request_id, progress=m.progress, state=state)
        )
        if was_canceled:
            return goal.canceled(result)
        return result
