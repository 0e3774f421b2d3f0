"""The MuJoCo backend: the simulated robot, the controller core and its 1 kHz loop.

The loop runs on its own thread in simulated time: read the joints, run one controller
cycle, write the torques, step the physics; it publishes the joint feedback (default
200 Hz), the server state (default 50 Hz) and the clock (100 Hz) in simulated time, and
paces itself to ``speed`` times real time (``speed=0``: as fast as it can).

>>> with Gateway(SimBackend(speed=1.0)) as gw:     # doctest: +SKIP
...     gw.wait()
"""

from __future__ import annotations

import gc
import logging
import threading
import time
from typing import Any, Literal

import msgspec
import numpy as np

from gateway.control.controller import Controller, State
from gateway.control.kinematics import Kinematics
from gateway.provider import Backend, GoalHandle, Hub
from gateway.robot import HOME, limits_from_description, mjcf
from gateway.robot.parts import Tool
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

from . import world
from .periphery import PROVIDES as PERIPHERY
from .periphery import Periphery
from .robot import MujocoRobot

log = logging.getLogger("robot_gateway.sim")

JOINT_FB = "/feedback/joint"
STATE_FB = "/feedback/robot_server_state"
PROVIDES = (
    frozenset(
        {
            JOINT_FB,
            STATE_FB,
            "/control/joint_position",
            "/control/set_property",
            "/control/move_robot",
            "/control/streaming_command",
        }
    )
    | PERIPHERY
)


def parse_end_effector(spec: str) -> tuple[Tool, Tool]:
    """``hands``, ``grippers``, or per arm: ``left=hand,right=gripper``."""
    if spec in ("hands", "grippers"):
        t: Tool = "hand" if spec == "hands" else "gripper"
        return (t, t)
    out: dict[str, Tool] = {}
    for part in spec.split(","):
        side, _, tool = part.partition("=")
        if side.strip() not in ("left", "right") or tool.strip() not in ("hand", "gripper"):
            raise ValueError(
                f"end effector {spec!r}: use hands, grippers or "
                "left=hand|gripper,right=hand|gripper"
            )
        out[side.strip()] = tool.strip()  # type: ignore[assignment]
    return (out.get("left", "hand"), out.get("right", "hand"))


class SimBackend(Backend):
    """The gateway's default backend: a MuJoCo simulation of the robot."""

    name = "mujoco"
    clock: Literal["sim", "wall"] = "sim"
    provides = PROVIDES

    def __init__(
        self,
        speed: float = 1.0,
        joint_rate: float = 200.0,
        state_rate: float = 50.0,
        stream_watchdog: float = 0.2,
        timestep: float = 0.001,
        scene: str = "room",
        end_effector: str = "hands",
    ) -> None:
        if speed < 0:
            raise ValueError(f"speed must be >= 0 (0: as fast as possible), got {speed}")
        for what, rate in (("joint_rate", joint_rate), ("state_rate", state_rate)):
            if not 1.0 <= rate <= 1.0 / timestep:
                raise ValueError(f"{what} must be in [1, {1 / timestep:g}] Hz, got {rate}")
        self.speed = speed
        self.tools = parse_end_effector(end_effector)
        self.scene = scene
        xml = mjcf(world=world.scene(scene), timestep=timestep, floating=True, tools=self.tools)
        home = np.array([HOME[n] for n in JOINT_NAMES])
        self.robot = MujocoRobot(xml, HOME)
        # the controller's model: the same robot, tools rigid on the wrists, base fixed
        self.kin = Kinematics(mjcf(timestep=timestep, tools=self.tools, rigid=True), home)
        self.periphery = Periphery(self.robot.model, self.robot.data, self.tools)
        self.controller = Controller(
            self.kin,
            limits_from_description(),
            self.robot.friction,
            self.robot.dt,
            home,
            stream_watchdog,
        )
        self._joint_every = max(1, round(1.0 / (joint_rate * self.robot.dt)))
        self._state_every = max(1, round(1.0 / (state_rate * self.robot.dt)))
        self._clock_every = max(1, round(0.01 / self.robot.dt))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._cycle = 0
        self.cycle_times: list[float] | None = None  # set to [] to record loop costs
        #: set to [] to record the control loop proper: read, controller, write (what
        #: runs on a real robot; the rest of a cycle is the simulator's physics)
        self.control_times: list[float] | None = None
        self.state = State()
        self._state_lock = threading.Lock()
        self._hooks: list[Any] = []  # called each cycle in the loop (tests, viewer)
        self._tickets: dict[int, tuple[Any, Any]] = {}
        self._tickets_lock = threading.Lock()

    # --- clock and life -----------------------------------------------------------------

    def now(self) -> Time:
        return Time.from_seconds(self.robot.time)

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
        gc.unfreeze()  # and let what we leave behind be collected again

    def on_cycle(self, fn: Any) -> None:
        """Run ``fn(robot)`` in the loop before each step (to push the robot, say)."""
        self._hooks.append(fn)

    def _loop(self) -> None:
        robot, ctl = self.robot, self.controller
        wall0 = time.perf_counter()
        sim0 = robot.time
        try:
            while not self._stop.is_set():
                c0 = time.perf_counter()
                k0 = self._cycle
                t, q, qd, wrench = robot.read()
                tau, enabled = ctl.update(t, q, qd)
                robot.write(tau, enabled)
                if self.control_times is not None:
                    self.control_times.append(time.perf_counter() - c0)
                if k0 % 2 == 0:  # hands, grippers and wheels are servoed at 500 Hz
                    self.periphery.update(t, 2 * robot.dt)
                for fn in self._hooks:
                    fn(robot)
                robot.step()
                self._cycle += 1
                k = self._cycle
                self.periphery.publish(k, t, self.hub)
                if k % self._joint_every == 0:
                    self._publish_joints(t, q, qd, robot.applied)
                if k % self._state_every == 0:
                    self._publish_state(ctl.take_snapshot(t, q, qd, wrench))
                if k % self._clock_every == 0:
                    self.hub.publish_clock(Time.from_seconds(t))
                if self.cycle_times is not None:
                    self.cycle_times.append(time.perf_counter() - c0)
                if self.speed > 0:  # every cycle: a command waits for at most one
                    ahead = (robot.time - sim0) / self.speed - (time.perf_counter() - wall0)
                    if ahead > 0.0002:
                        time.sleep(ahead)
                    elif ahead < -0.5:  # fell behind (a pause): do not race to catch up
                        wall0 = time.perf_counter() - (robot.time - sim0) / self.speed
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
        elif name in PERIPHERY:
            self.periphery.on_command(name, msg)
        else:
            super().on_command(name, msg)

    def call(self, name: str, request: Any) -> msgspec.Struct:
        if name == "/control/set_property":
            rid, ok, message = self.controller.set_property(request.property_type, request.parsed())
            return SetProperty_Response(request_id=rid, success=ok, message=message)
        return super().call(name, request)

    def accept(self, name: str, goal: Any) -> None:
        if name == "/control/move_robot":  # take the goal's place in line now
            with self._tickets_lock:
                self._tickets[id(goal)] = (goal, self.controller.reserve(goal.type != "StopMove"))

    def execute(self, name: str, goal: GoalHandle) -> msgspec.Struct | None:
        if name != "/control/move_robot":
            return super().execute(name, goal)
        ctl = self.controller
        with self._tickets_lock:
            _, ticket = self._tickets.pop(id(goal.goal), (None, None))
        m = ctl.submit(goal.goal, ticket)
        canceled = False
        while not m.done.wait(0.05):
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
