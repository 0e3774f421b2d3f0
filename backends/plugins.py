"""The project's own backends as plug-ins, named by the entry points in pyproject.toml
(group ``robot_gateway.backends``), as an out-of-tree backend is (docs/backends.md).

This module stays light: each ``build`` imports its backend (MuJoCo, Pinocchio) only
when called, so ``rgw serve --backend list`` shows them without loading either.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Final, Literal

import msgspec

from gateway.plugins import BackendPlugin, NoOptions
from gateway.provider import Backend, NullBackend

#: hands, grippers, or per arm (gateway.robot.parts.end_effector reads it)
END_EFFECTOR: Final = (
    r"^(hands|grippers|(left|right)=(hand|gripper)(,(left|right)=(hand|gripper))?)$"
)
Rate = Annotated[float, msgspec.Meta(ge=1.0, le=1000.0)]
Speed = Annotated[float, msgspec.Meta(ge=0.0)]
EndEffector = Annotated[str, msgspec.Meta(pattern=END_EFFECTOR)]


class MujocoOptions(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``rgw serve --backend mujoco -o KEY=VALUE``: the simulation with no cameras
    (``rgw sim`` has the flags for them)."""

    speed: Speed = 1.0  # simulated seconds per wall second; 0: as fast as possible
    joint_rate: Rate = 200.0  # Hz of /feedback/joint
    state_rate: Rate = 50.0  # Hz of /feedback/robot_server_state
    scene: Literal["room", "grasp", "obstacles"] = "room"
    end_effector: EndEffector = "hands"
    navigation: bool = True  # the navigation stack and its maps
    map_dir: str | None = None  # the map folder (default STATE_DIR/maps)


class PinocchioOptions(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``rgw serve --backend pinocchio -o KEY=VALUE``: the 20 joints, no world."""

    speed: Speed = 1.0
    joint_rate: Rate = 200.0
    state_rate: Rate = 50.0
    end_effector: EndEffector = "hands"  # the tools' mass on the wrists


def _mujoco(o: MujocoOptions) -> Backend:
    from .sim import SimBackend  # MuJoCo and Pinocchio load only when asked for

    return SimBackend(
        speed=o.speed,
        joint_rate=o.joint_rate,
        state_rate=o.state_rate,
        scene=o.scene,
        end_effector=o.end_effector,
        navigation=o.navigation,
        map_dir=Path(o.map_dir).absolute() if o.map_dir else None,
    )


def _pinocchio(o: PinocchioOptions) -> Backend:
    from .pinocchio import PinocchioBackend

    return PinocchioBackend(
        speed=o.speed,
        joint_rate=o.joint_rate,
        state_rate=o.state_rate,
        end_effector=o.end_effector,
    )


class Ros2Options(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``rgw serve --backend ros2 -o KEY=VALUE``: the robot's own ROS 2 system."""

    domain_id: Annotated[int, msgspec.Meta(ge=0, le=232)] | None = None  # None: ROS_DOMAIN_ID
    namespace: str = ""  # the robot's ROS namespace
    ros_names: Literal["plain", "sim"] = "plain"  # sim: a vendor simulator's twins
    service_timeout: Annotated[float, msgspec.Meta(gt=0)] = 30.0  # s for a robot's answer


def _ros2(o: Ros2Options) -> Backend:
    from .ros2 import make  # rclpy loads only when asked for

    return make(
        domain_id=o.domain_id,
        namespace=o.namespace,
        ros_names=o.ros_names,
        service_timeout=o.service_timeout,
    )


def _none(o: NoOptions) -> Backend:
    return NullBackend()


SIM_MODULES: Final = ("mujoco", "pinocchio", "ruckig", "scipy", "gtsam", "skimage")

none: Final = BackendPlugin(build=_none, summary="no robot: every robot endpoint is unavailable")
mujoco: Final = BackendPlugin(
    build=_mujoco,
    options=MujocoOptions,
    summary="the MuJoCo simulation of the robot, its base, tools, sensors and world",
    extra="sim",
    requires=SIM_MODULES,
)
pinocchio: Final = BackendPlugin(
    build=_pinocchio,
    options=PinocchioOptions,
    summary="the 20 joints integrated with Pinocchio (no base, tools or world)",
    extra="sim",
    requires=("pinocchio", "ruckig"),
)

ros2: Final = BackendPlugin(
    build=_ros2,
    options=Ros2Options,
    summary="the robot's own ROS 2 system, relayed (an rclpy node on its graph)",
    extra="ros2",
    requires=("rclpy",),
)

#: the entry points pyproject.toml declares, for an install whose metadata predates them
#: (an editable install made before; ``gateway.plugins.load``)
BUILTIN: Final = {
    "none": "backends.plugins:none",
    "mujoco": "backends.plugins:mujoco",
    "pinocchio": "backends.plugins:pinocchio",
    "ros2": "backends.plugins:ros2",
}
