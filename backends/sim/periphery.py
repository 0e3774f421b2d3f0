"""Everything of the simulated robot beyond the 20 joints: hands or grippers, the swerve
base and its odometry, the IMU and the lidars (sections 3, 4 and 5 of the document).

:class:`Periphery` runs in the 1 kHz loop beside the controller: ``update`` drives the
parts' actuators each cycle, ``publish`` sends their topics at their rates, and
``on_command`` takes their commands (checked by the schemas already; here only what
needs the robot: a command to a tool that is not fitted).
"""

from __future__ import annotations

import math
from typing import Any, Final

import mujoco
import numpy as np

from gateway.provider import Hub
from gateway.robot.parts import Tool
from schemas import (
    GRIPPER_JOINTS,
    HAND_JOINTS,
    UNKNOWN,
    CommandError,
    GripperState,
    HandState,
    Header,
    Imu,
    LaserScan,
    Odometry,
    OmniChassis,
    Point,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    Quaternion,
    Time,
    Twist,
    TwistWithCovariance,
    Vector3,
)

from . import sensors
from .chassis import SwerveBase
from .tools import Gripper, Hand

SIDES: Final = ("left", "right")
TOOL_TOPICS: Final = {
    "hand": ("/feedback/hand/{}", "/control/hand/{}"),
    "gripper": ("/feedback/gripper/{}", "/control/gripper/{}"),
}
PROVIDES: Final = frozenset(
    {t.format(s) for pair in TOOL_TOPICS.values() for t in pair for s in SIDES}
    | {
        "/control/cmd_vel",
        "/control/omni_chassis",
        "/feedback/omni_chassis_motors",
        "/feedback/odom",
        "/imu/chassis/refined",
        "/laser_scan/front",
        "/laser_scan/rear",
    }
)
#: Publication periods, in control cycles of 1 ms.
EVERY: Final = {"tools": 20, "chassis": 20, "pose": 20, "imu": 10, "scan": 100}
#: sim only (docs/wire.md): the true pose of base_footprint in the world, which is the
#: reference map's ``map`` frame (ruling 15); what tests and benchmarks compare with
GROUND_TRUTH: Final = "/_sim/ground_truth"
ODOM_COV: Final = [0.0] * 36
for _i, _v in ((0, 1e-3), (7, 1e-3), (14, 1e-6), (21, 1e-6), (28, 1e-6), (35, 4e-3)):
    ODOM_COV[_i] = _v


def _diag3(sigma: float) -> list[float]:
    v = sigma * sigma
    return [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v]


def _yaw_quat(yaw: float) -> Quaternion:
    return Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


class Periphery:
    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, tools: tuple[Tool, Tool]
    ) -> None:
        self.tools = dict(zip(SIDES, tools, strict=True))
        self.hands = {s: Hand(model, data, s) for s, t in self.tools.items() if t == "hand"}
        self.grippers = {
            s: Gripper(model, data, s) for s, t in self.tools.items() if t == "gripper"
        }
        self.base = SwerveBase(model, data)
        self.imu = sensors.Imu(model, data)
        self.lidars = {
            "front": sensors.Lidar(model, data, "laser_forward_link", seed=2),
            "rear": sensors.Lidar(model, data, "laser_back_link", seed=3),
        }
        self.t = 0.0
        self._footprint = model.site("base_footprint").id
        self._d = data

    def true_pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of base_footprint in the world."""
        p = self._d.site_xpos[self._footprint]
        R = self._d.site_xmat[self._footprint]
        return float(p[0]), float(p[1]), math.atan2(float(R[3]), float(R[0]))

    # --- commands (Zenoh threads) ------------------------------------------------------

    def on_command(self, name: str, msg: Any) -> None:
        if name == "/control/cmd_vel":
            self.base.command_twist(msg.linear.x, msg.angular.z, self.t)
            return
        if name == "/control/omni_chassis":
            self.base.command_modules(msg.position, msg.speed, self.t)
            return
        kind, side = name.split("/")[2], name.split("/")[3]
        fitted = self.tools[side]
        if kind != fitted:
            raise CommandError(
                "not_fitted",
                f"the {side} arm carries a {fitted}, not a {kind} (rgw sim --end-effector)",
                "",
            )
        if kind == "hand":
            self.hands[side].command(msg.canonical_names(), msg.mode, msg.value)
        else:
            self.grippers[side].command(msg.position[0])

    def hold(self, t: float) -> None:
        """The whole robot holds: the base comes to rest within its limits, the hands
        and grippers stop moving and keep their grip."""
        self.base.stop(t)
        for hand in self.hands.values():
            hand.hold()
        for gripper in self.grippers.values():
            gripper.hold()

    # --- the loop ------------------------------------------------------------------------

    def update(self, t: float, dt: float) -> None:
        self.t = t
        self.base.update(t, dt)
        for h in self.hands.values():
            h.update(dt)
        for g in self.grippers.values():
            g.update(dt)

    def rates(self, dt: float) -> dict[str, float]:
        """What ``publish`` publishes at a fixed rate, in Hz of the simulation's clock
        (``dt``: the control period it is called at)."""
        hz = {what: 1.0 / (every * dt) for what, every in EVERY.items()}
        tools = {t.format(s): hz["tools"] for t, _ in TOOL_TOPICS.values() for s in SIDES}
        return {
            **tools,
            "/feedback/odom": hz["chassis"],
            "/feedback/omni_chassis_motors": hz["chassis"],
            "/imu/chassis/refined": hz["imu"],
            "/laser_scan/front": hz["scan"],
            "/laser_scan/rear": hz["scan"],
        }

    def publish(self, k: int, t: float, hub: Hub) -> None:
        stamp = Time.from_seconds(t)
        if k % EVERY["tools"] == 0:
            self._publish_tools(stamp, hub)
        if k % EVERY["chassis"] == 0:
            self._publish_chassis(stamp, hub)
        if k % EVERY["pose"] == 0:  # sim only: the base's true pose in the world
            x, y, yaw = self.true_pose()
            hub.publish(
                GROUND_TRUTH,
                PoseStamped(
                    header=Header(stamp=stamp, frame_id="world"),
                    pose=Pose(position=Point(x=x, y=y), orientation=_yaw_quat(yaw)),
                ),
            )
        if k % EVERY["imu"] == 0:
            q, g, a = self.imu.read()
            hub.publish(
                "/imu/chassis/refined",
                Imu(
                    header=Header(stamp=stamp, frame_id="imu_chassis_link"),
                    orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
                    orientation_covariance=_diag3(sensors.ORIENT_SIGMA),
                    angular_velocity=Vector3(x=g[0], y=g[1], z=g[2]),
                    angular_velocity_covariance=_diag3(sensors.GYRO_SIGMA),
                    linear_acceleration=Vector3(x=a[0], y=a[1], z=a[2]),
                    linear_acceleration_covariance=_diag3(sensors.ACCEL_SIGMA),
                ),
            )
        half = EVERY["scan"] // 2  # the two lidars take turns, half a period apart
        for offset, (which, frame) in (
            (0, ("front", "laser_forward_link")),
            (half, ("rear", "laser_back_link")),
        ):
            if k % EVERY["scan"] == offset:
                self._publish_scan(which, frame, stamp, hub)

    def _publish_tools(self, stamp: Time, hub: Hub) -> None:
        for side in SIDES:
            hand, grip = self.hands.get(side), self.grippers.get(side)
            if hand is not None:
                pos, vel, cur, state = hand.feedback()
                hs = HandState(
                    header=Header(stamp=stamp, frame_id=f"{side}_hand"),
                    name=list(HAND_JOINTS),
                    position=pos,
                    velocity=vel,
                    current=cur,
                    state=state,
                )
            else:
                hs = HandState(
                    header=Header(stamp=stamp, frame_id=f"{side}_hand"),
                    name=list(HAND_JOINTS),
                    position=[0.0] * 6,
                    velocity=[0.0] * 6,
                    current=[0.0] * 6,
                    state=[UNKNOWN] * 6,
                )
            hub.publish(f"/feedback/hand/{side}", hs)
            if grip is not None:
                gpos, gstate = grip.feedback()
            else:
                gpos, gstate = [0.0], [UNKNOWN]
            hub.publish(
                f"/feedback/gripper/{side}",
                GripperState(
                    header=Header(stamp=stamp, frame_id=f"{side}_gripper"),
                    name=list(GRIPPER_JOINTS),
                    position=gpos,
                    state=gstate,
                ),
            )

    def _publish_chassis(self, stamp: Time, hub: Hub) -> None:
        angles, speeds = self.base.reported()
        hub.publish(
            "/feedback/omni_chassis_motors",
            OmniChassis(
                header=Header(stamp=stamp, frame_id="base_link"),
                position=angles.tolist(),
                speed=speeds.tolist(),
            ),
        )
        x, y, yaw = self.base.odom
        vx, vy, wz = self.base.odom_twist
        # within the document's ranges, [-1, 1] m/s and rad/s (the odometry's 1 % wheel
        # radius error may read a wheel at its limit as a little over)
        vx_r, wz_r = max(-1.0, min(1.0, float(vx))), max(-1.0, min(1.0, float(wz)))
        hub.publish(
            "/feedback/odom",
            Odometry(
                header=Header(stamp=stamp, frame_id="odom"),
                child_frame_id="base_footprint",
                pose=PoseWithCovariance(
                    pose=Pose(
                        position=Point(x=float(x), y=float(y)), orientation=_yaw_quat(float(yaw))
                    ),
                    covariance=list(ODOM_COV),
                ),
                twist=TwistWithCovariance(
                    twist=Twist(linear=Vector3(x=vx_r, y=float(vy)), angular=Vector3(z=wz_r)),
                    covariance=list(ODOM_COV),
                ),
            ),
        )

    def _publish_scan(self, which: str, frame: str, stamp: Time, hub: Hub) -> None:
        r = self.lidars[which].scan()
        inc = sensors.LIDAR_FOV / (sensors.LIDAR_RAYS - 1)
        hub.publish(
            f"/laser_scan/{which}",
            LaserScan(
                header=Header(stamp=stamp, frame_id=frame),
                angle_min=-sensors.LIDAR_FOV / 2,
                angle_max=sensors.LIDAR_FOV / 2,
                angle_increment=inc,
                time_increment=(1.0 / sensors.SCAN_HZ) / sensors.LIDAR_RAYS,
                scan_time=1.0 / sensors.SCAN_HZ,
                range_min=sensors.RANGE_MIN,
                range_max=sensors.RANGE_MAX,
                ranges=r.tolist(),
                intensities=np.where(np.isfinite(r), 100.0, 0.0).tolist(),
            ),
        )
