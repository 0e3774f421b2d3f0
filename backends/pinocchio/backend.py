"""The controller core on the Pinocchio plant: sections 1-2 of the interface, no world.

The same :class:`~gateway.control.core.RobotCore` the MuJoCo backend runs, over
:class:`~backends.pinocchio.plant.PinocchioPlant`: move_robot, set_property,
joint_position, the streams and the feedback work; the base, tools and sensors answer
that they are unavailable.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from gateway.control.core import RobotCore
from gateway.control.kinematics import Kinematics
from gateway.robot import HOME, limits_from_description, mjcf
from gateway.robot.parts import parse_end_effector
from schemas import JOINT_NAMES

from .plant import PinocchioPlant


class PinocchioBackend(RobotCore):
    """``end_effector`` (hands, grippers, or ``left=hand,right=gripper``) sets the mass on
    each wrist (the tools, rigid)."""

    name = "pinocchio"
    clock: Literal["sim", "wall"] = "sim"

    def __init__(
        self,
        speed: float = 1.0,
        joint_rate: float = 200.0,
        state_rate: float = 50.0,
        stream_watchdog: float = 0.2,
        timestep: float = 0.001,
        end_effector: str = "hands",
    ) -> None:
        tools = parse_end_effector(end_effector)
        self.end_effectors = f"left={tools[0]},right={tools[1]}"
        home = np.array([HOME[n] for n in JOINT_NAMES])
        kin = Kinematics(mjcf(timestep=timestep, tools=tools, rigid=True), home)
        self.robot = PinocchioPlant(kin.model.copy(), home, timestep)
        super().__init__(
            self.robot,
            kin,
            limits_from_description(),
            home,
            speed=speed,
            joint_rate=joint_rate,
            state_rate=state_rate,
            stream_watchdog=stream_watchdog,
        )
