"""The MuJoCo backend: the simulated robot as the controller core's plant, and around it
the base, the hands or grippers, the sensors and the world.

The loop, the feedback, the goals, the properties and the streams are the core's
(:class:`gateway.control.core.RobotCore`); this backend brings the plant
(:class:`~backends.sim.robot.MujocoRobot`) and its periphery, servoed at 500 Hz in the
same loop and published from it, all in simulated time.

>>> with Gateway(SimBackend(speed=1.0)) as gw:     # doctest: +SKIP
...     gw.wait()
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Final, Literal

import msgspec
import numpy as np

from gateway.control.core import PROVIDES as CORE
from gateway.control.core import RobotCore
from gateway.control.kinematics import Kinematics
from gateway.control.safety import Fault
from gateway.provider import Hub, Provider, SimHandler
from gateway.robot import HOME, limits_from_description, mjcf
from gateway.robot.parts import parse_end_effector
from gateway.robot.urdf import FrameTree
from gateway.supervisor import atomic_write
from schemas import JOINT_NAMES, CommandError, Time
from schemas.protocol import (
    SimMotorDropout_Request,
    SimPlaceBox_Request,
    SimPlaceObstacle_Request,
    SimReply,
)

from . import world
from .cameras import Rig, SimCameras
from .charging import ChargingContacts
from .chassis import MAX_WHEEL_SPEED, within_wheel_limit
from .grasp_box import GraspBox
from .obstacles import Obstacles
from .periphery import PROVIDES as PERIPHERY
from .periphery import Periphery
from .robot import MujocoRobot

PROVIDES = CORE | PERIPHERY
#: what moves the base: refused during a protective stop
log = logging.getLogger("robot_gateway.sim")
AUTONOMOUS = 1
#: sim only: whether the charging contacts touch (docs/navigation.md), every 100 cycles
CHARGING: Final = "/_sim/charging"
CHARGING_EVERY: Final = 100


class SimBackend(RobotCore):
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
        navigation: bool = True,
        map_dir: Path | None = None,
        cameras: Rig | None = None,
    ) -> None:
        if speed < 0:
            raise ValueError(f"speed must be >= 0 (0: as fast as possible), got {speed}")
        for what, rate in (("joint_rate", joint_rate), ("state_rate", state_rate)):
            if not 1.0 <= rate <= 1.0 / timestep:
                raise ValueError(f"{what} must be in [1, {1 / timestep:g}] Hz, got {rate}")
        self.tools = parse_end_effector(end_effector)
        self.end_effectors = f"left={self.tools[0]},right={self.tools[1]}"
        self.scene = scene
        self.navigation = navigation
        self._first_start = False  # companions() seeded a new state directory
        self.map_dir = map_dir
        xml = mjcf(world=world.scene(scene), timestep=timestep, floating=True, tools=self.tools)
        home = np.array([HOME[n] for n in JOINT_NAMES])
        self.robot = MujocoRobot(xml, HOME)
        self.periphery = Periphery(self.robot.model, self.robot.data, self.tools)
        self._cmd_vel_scaled: tuple[float, float] | None = None  # what was last said
        self.obstacles = Obstacles(self.robot.model, self.robot.data)
        self.grasp_box = GraspBox(self.robot.model, self.robot.data, scene)
        self.charging = ChargingContacts(self.robot.model, self.robot.data)
        super().__init__(
            self.robot,
            # the controller's model: the same robot, tools rigid on the wrists, base fixed
            Kinematics(mjcf(timestep=timestep, tools=self.tools, rigid=True), home),
            limits_from_description(),
            home,
            speed=speed,
            joint_rate=joint_rate,
            state_rate=state_rate,
            stream_watchdog=stream_watchdog,
        )
        #: the cameras' renderer process (``cameras``: the rig; None: no cameras)
        self.cameras = (
            SimCameras(xml, self.robot.model, cameras, speed) if cameras is not None else None
        )
        if self.cameras is not None:
            self.provides = PROVIDES | self.cameras.provides
            self.on_cycle(self.cameras.serve)

    def start(self, hub: Hub) -> None:
        super().start(hub)
        if self.cameras is not None:
            self.cameras.start(hub)

    def available(self, name: str) -> bool:
        if self.cameras is not None and name in self.cameras.provides:
            return self.cameras.running  # a dead renderer publishes nothing
        # /control/hand/left, /control/gripper/right: the tool an arm does not carry takes
        # no command (refused, not_fitted); its feedback is still published (UNKNOWN)
        parts = name.split("/")
        if (
            len(parts) == 4
            and parts[1] == "control"
            and parts[2] in ("hand", "gripper")
            and parts[3] in ("left", "right")
            and self.tools[0 if parts[3] == "left" else 1] != parts[2]
        ):
            return False
        return super().available(name)

    def rates(self) -> dict[str, float]:
        out = {**super().rates(), **self.periphery.rates(self.robot.dt)}
        if self.cameras is not None:
            out.update(self.cameras.rates())
        return out

    def closing(self) -> None:
        if self.cameras is not None:
            self.cameras.closing()  # its exit (a nice-10 process) runs beside the stops

    def stop(self) -> None:
        super().stop()  # the loop first: it feeds the cameras
        if self.cameras is not None:
            self.cameras.stop()

    # --- the navigation stack -----------------------------------------------------------

    extra_topics = (("/_sim/ground_truth", "state"), (CHARGING, "state"))

    def companions(self, state_dir: Path | None) -> list[Provider]:
        """The simulated robot's navigation stack, with its maps in ``map_dir`` (default
        ``state_dir/maps``); none without a state directory. On the first start (no
        ``navstack.json`` yet) the folder gets the reference map ``room``, loaded, and
        the start-up mode becomes AUTONOMOUS (ruling 15); a removed ``room`` is never
        seeded again."""
        if state_dir is None or not self.navigation:
            return []
        from backends.navstack import providers
        from backends.navstack.map_store import MapStore

        from .reference_map import reference_map, scene_model

        map_dir = self.map_dir or state_dir / "maps"
        marker = state_dir / "navstack.json"
        if not marker.exists():
            store = MapStore(map_dir)
            if not store.exists("room"):
                store.save("room", reference_map(scene_model("room")))
            self._first_start = True  # the supervisor starts it AUTONOMOUS (ruling 15)
            atomic_write(marker, json.dumps({"map": "room"}).encode())
            log.info("first start: seeded %s with the reference map 'room'", map_dir)
        return providers(map_dir, marker, base=self)

    def initial_startup_mode(self) -> int | None:
        """AUTONOMOUS on the first start, when the reference map is seeded (ruling 15):
        a new user has a localized robot at once. The supervisor writes it."""
        return AUTONOMOUS if self._first_start else None

    # --- the periphery in the core's loop ---------------------------------------------

    def frame_tree(self) -> FrameTree:
        """The fitted tools' frame tree: the gateway's ``tf`` and URDF."""
        return FrameTree(self.tools)

    def before_step(self, k: int, t: float) -> None:
        self.obstacles.apply()
        self.grasp_box.apply()
        if k % 2 == 0:  # hands, grippers and wheels are servoed at 500 Hz
            self.periphery.update(t, 2 * self.robot.dt)

    def after_step(self, k: int, t: float) -> None:
        self.periphery.publish(k, t, self.hub)
        if k % CHARGING_EVERY == 0:
            self.hub.publish(CHARGING, self.charging.state(Time.from_seconds(t)))

    def sim_services(self) -> dict[str, tuple[type[msgspec.Struct], SimHandler]]:
        return {
            "motor_dropout": (SimMotorDropout_Request, self._motor_dropout),
            "place_obstacle": (SimPlaceObstacle_Request, self._place_obstacle),
            "place_box": (SimPlaceBox_Request, self._place_box),
        }

    def _place_box(self, req: SimPlaceBox_Request) -> SimReply:
        self.grasp_box.check(req.x, req.y, req.yaw)
        self.grasp_box.place(req.x, req.y, req.yaw)
        return SimReply(
            success=True,
            message=f"placed the box at ({req.x:g}, {req.y:g}) m, yaw {req.yaw:g} rad",
        )

    def _motor_dropout(self, req: SimMotorDropout_Request) -> SimReply:
        self.controller.motor_dropout(JOINT_NAMES.index(req.joint), req.seconds)
        return SimReply(
            success=True, message=f"{req.joint} drops out of EtherCAT OP for {req.seconds:g} s"
        )

    def _place_obstacle(self, req: SimPlaceObstacle_Request) -> SimReply:
        ob = self.obstacles
        if req.park:
            ob.check_name(req.name)
            ob.park(req.name)
            return SimReply(success=True, message=f"parked {req.name} below the floor")
        ob.check(req.name, req.x, req.y, req.yaw, self.periphery.true_pose())
        ob.place(req.name, req.x, req.y, req.yaw)
        return SimReply(
            success=True,
            message=f"placed {req.name} at ({req.x:g}, {req.y:g}) m, yaw {req.yaw:g} rad",
        )

    def protective_stop(self, fault: Fault) -> None:
        # the whole robot holds: the base comes to rest, the hands and grippers stop
        # where they are and keep their grip (a held object is not dropped)
        self.periphery.hold(self.robot.time)

    def hold(self, why: str) -> None:
        """The base comes to rest within its acceleration limits, the hands and
        grippers stop moving (keeping their grip), and the joints hold
        (:meth:`RobotCore.hold`)."""
        self.periphery.hold(self.robot.time)
        super().hold(why)

    def on_command(self, name: str, msg: Any) -> None:
        if name in PERIPHERY and self.in_protective_stop():  # the base, hands, grippers
            raise CommandError(
                "robot_error" if self.controller.error else "robot_init",
                f"{name} refused: {self.protective_stop_reason()}",
            )
        if name == "/control/cmd_vel":
            self._tell_scaling(msg.linear.x, msg.angular.z)
        if name in PERIPHERY:
            self.periphery.on_command(name, msg)
        else:
            super().on_command(name, msg)

    def _tell_scaling(self, vx: float, wz: float) -> None:
        """A twist that would run a wheel over the document's 1 m/s is scaled down as a
        whole (the path's curvature kept, :func:`.chassis.within_wheel_limit`): said on
        ``_gateway/events`` once per change of what the base gets, not per command."""
        svx, swz = within_wheel_limit(vx, wz)
        scaled = (round(svx, 3), round(swz, 3)) if (svx, swz) != (vx, wz) else None
        if scaled == self._cmd_vel_scaled:
            return
        self._cmd_vel_scaled = scaled
        if scaled is not None:
            self.hub.report(
                "/control/cmd_vel",
                "scaled",
                f"linear.x {vx:g} m/s, angular.z {wz:g} rad/s scaled to {scaled[0]:g} m/s, "
                f"{scaled[1]:g} rad/s ({scaled[0] / vx if vx else scaled[1] / wz:.2f}x): a "
                f"wheel would run over {MAX_WHEEL_SPEED:g} m/s (the document's range); the "
                "ratio of the two, the path's curvature, is kept",
                level="info",
            )
