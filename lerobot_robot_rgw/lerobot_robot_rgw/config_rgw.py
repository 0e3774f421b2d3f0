"""The robot's configuration, as ``--robot.*`` flags of lerobot's scripts."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.robots.config import RobotConfig


@RobotConfig.register_subclass("rgw")
@dataclass(kw_only=True)
class RgwConfig(RobotConfig):
    #: the gateway's Zenoh locator (rgw sim listens on tcp/127.0.0.1:7447)
    locator: str = "tcp/127.0.0.1:7447"
    namespace: str = ""
    #: grippers or hands: which entries observation.state and action have
    end_effector: str = "grippers"
    #: the robot's cameras kept as observation.images.NAME (left_eye, camera_r, ...)
    cameras_names: list[str] = field(default_factory=list)
    #: the rate lerobot's loop runs at: the joint stream's frames come this often
    fps: int = 30
    #: refuse to move unless the supervisor says ACT mode (the issue's rule)
    require_act_mode: bool = True
